"""Deleting finished jobs: on request, after a retention period, and to keep the store in bounds."""

from __future__ import annotations

from collections.abc import Callable
from datetime import UTC, datetime, timedelta

from .artifacts import JobArtifacts
from .readers import JobReaders
from .store import JobStore

__all__ = ["Retention"]


class Retention:
    """What goes when a finished job is deleted, and which jobs go by themselves.

    Parameters
    ----------
    store : JobStore
    artifacts : JobArtifacts
    days : float or None
        Finished jobs older than this are deleted; None keeps them until deleted by hand.
    max_store_bytes : int or None
        With ``days`` set, the oldest finished jobs are deleted while the frame store holds
        this much or more.
    readers : JobReaders, optional
        Downloads in flight: a deleted job's files go once they have ended.
    """

    def __init__(
        self,
        store: JobStore,
        artifacts: JobArtifacts,
        days: float | None = None,
        max_store_bytes: int | None = None,
        readers: JobReaders | None = None,
    ) -> None:
        self.store = store
        self.artifacts = artifacts
        self.readers = readers or JobReaders()
        self.days = days
        self.max_store_bytes = max_store_bytes

    def delete(self, job_id: str) -> bool:
        """Delete a finished job: its folder, events, frames and the files no other job uses.

        Returns False, deleting nothing, when the job is unknown or has not finished.
        """
        orphans = self.store.delete(job_id)
        if orphans is None:
            return False

        def remove() -> None:
            self.artifacts.remove_job(job_id)
            self.artifacts.frames.remove(orphans)

        self.readers.after_downloads(job_id, remove)
        return True

    def expire(self, now: datetime | None = None) -> int:
        """Delete the jobs that finished more than ``days`` ago; returns how many."""
        if self.days is None:
            return 0
        cutoff = (now or datetime.now(UTC)) - timedelta(days=self.days)
        return self._delete_while(lambda: self.store.finished_before(cutoff))

    def make_room(self) -> int:
        """With retention on, delete the oldest finished jobs until the store is under its limit."""
        limit = self.max_store_bytes
        if self.days is None or limit is None:
            return 0
        return self._delete_while(
            lambda: (
                self.store.finished_before(None, 10) if self.store.stored_bytes() > limit else []
            )
        )

    def _delete_while(self, candidates: Callable[[], list[str]]) -> int:
        deleted = 0
        while ids := candidates():
            gone = sum(self.delete(job_id) for job_id in ids)
            if not gone:  # only jobs that started again meanwhile
                break
            deleted += gone
        return deleted

    def tick(self) -> int:
        """The periodic pass: expire, then make room. Returns how many jobs went."""
        return self.expire() + self.make_room()
