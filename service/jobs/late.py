"""Files that chunks of ended jobs store after their job's own sweep.

A chunk already rendering when its job ends (canceled, failed) still stores its frames and
announces their digests. They are gathered per job here and handed back for removal once the
job has been quiet for :data:`LATE_SWEEP_S`: by then its last chunk has finished storing.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterable

from ..storage import ContentStore
from .store import JobStore

__all__ = ["LATE_SWEEP_S", "LateFiles", "remove_unnamed", "sweep_unrecorded"]

log = logging.getLogger(__name__)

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

    def sweep(self, store: JobStore, frames: ContentStore, keep: set[str]) -> None:
        """Remove what is :meth:`due` that no frame names and ``keep`` (running jobs'
        chunks' files) does not hold."""
        remove_unnamed(store, frames, self.due() - keep, "chunks of ended jobs")


def remove_unnamed(store: JobStore, frames: ContentStore, digests: set[str], whose: str) -> None:
    """Remove the files of ``digests`` that no frame names (stored by ``whose``)."""
    if orphans := store.unreferenced(digests) if digests else []:
        frames.remove(orphans)
        log.info("removed %d unnamed frame file(s) stored by %s", len(orphans), whose)


def sweep_unrecorded(store: JobStore, frames: ContentStore) -> None:
    """After a crash: remove frames stored since the oldest unfinished job began that no
    record names (the chunk that stored them never reported)."""
    began = store.oldest_unfinished()
    if began is not None:
        swept = frames.sweep(store.referenced_digests(), began - 1.0)
        if swept:
            log.info("removed %d unrecorded frame file(s)", swept)
