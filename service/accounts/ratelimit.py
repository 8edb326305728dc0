"""A per-owner request rate: a token bucket each, refilled continuously."""

from __future__ import annotations

import math
import threading
import time

__all__ = ["RateLimiter"]


class RateLimiter:
    """At most ``per_minute`` requests a minute per owner, in bursts of up to ``burst``.

    Parameters
    ----------
    per_minute : float
    burst : int or None
        None: a tenth of a minute's worth, at least 5.
    """

    def __init__(self, per_minute: float, burst: int | None = None) -> None:
        self.rate = per_minute / 60.0
        self.burst = float(burst if burst is not None else max(5, math.ceil(per_minute / 10)))
        self._buckets: dict[str, tuple[float, float]] = {}
        self._lock = threading.Lock()

    def take(self, owner: str) -> float:
        """Spend one request of ``owner``'s; 0 if allowed, else seconds until one is."""
        now = time.monotonic()
        with self._lock:
            level, then = self._buckets.get(owner, (self.burst, now))
            level = min(self.burst, level + (now - then) * self.rate)
            if level >= 1.0:
                self._buckets[owner] = (level - 1.0, now)
                return 0.0
            self._buckets[owner] = (level, now)
            return (1.0 - level) / self.rate
