"""Downloads in flight, so that deleting a job never pulls a file from under one.

A delete forgets the job at once (new downloads answer 404), but the files it frees are
removed only when the last download of that job that had begun has ended. A download
registers before it checks that its job still exists, and a delete forgets the job before
it asks whether downloads are in flight: so either the download sees the job gone, or the
delete sees the download and waits for it.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

__all__ = ["JobReaders"]


class JobReaders:
    """Counts of downloads per job, and removals waiting for them to end."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._reading: dict[str, int] = {}
        self._waiting: dict[str, list[Callable[[], None]]] = {}

    def open(self, job_id: str) -> Callable[[], None]:
        """Count a download of ``job_id``; returns the call that ends it (safe to call twice)."""
        with self._lock:
            self._reading[job_id] = self._reading.get(job_id, 0) + 1
        ended = threading.Event()

        def release() -> None:
            with self._lock:
                if ended.is_set():
                    return
                ended.set()
                self._reading[job_id] -= 1
                if self._reading[job_id]:
                    return
                del self._reading[job_id]
                removals = self._waiting.pop(job_id, [])
            for remove in removals:
                remove()

        return release

    def after_downloads(self, job_id: str, remove: Callable[[], None]) -> None:
        """Run ``remove`` now, or when the downloads of ``job_id`` in flight have ended."""
        with self._lock:
            if self._reading.get(job_id):
                self._waiting.setdefault(job_id, []).append(remove)
                return
        remove()

    def in_flight(self, job_id: str) -> int:
        with self._lock:
            return self._reading.get(job_id, 0)
