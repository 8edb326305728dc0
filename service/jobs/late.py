"""Files that chunks of ended jobs store after their job's own sweep.

A chunk already rendering when its job ends (canceled, failed) still stores its frames and
announces their digests. They are gathered per job here and handed back for removal once the
job has been quiet for :data:`LATE_SWEEP_S`: by then its last chunk has finished storing.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable

__all__ = ["LATE_SWEEP_S", "LateFiles"]

#: Seconds after a job's last announcement before what it announced is swept.
LATE_SWEEP_S = 5.0


class LateFiles:
    """Digests announced by chunks of jobs no longer running; safe to share between threads."""

    def __init__(self) -> None:
        self._jobs: dict[str, tuple[float, set[str]]] = {}
        self._lock = threading.Lock()

    def add(self, job_id: str, digests: Iterable[str]) -> None:
        """A chunk of ``job_id`` (not running) is storing these."""
        with self._lock:
            _, known = self._jobs.get(job_id, (0.0, set()))
            self._jobs[job_id] = (time.monotonic(), known | set(digests))

    def due(self) -> set[str]:
        """The digests of jobs quiet for :data:`LATE_SWEEP_S`, forgotten here."""
        now = time.monotonic()
        with self._lock:
            quiet = [job for job, (last, _) in self._jobs.items() if now - last > LATE_SWEEP_S]
            return set().union(*(self._jobs.pop(job)[1] for job in quiet))
