"""Durable job state in SQLite (WAL): jobs, their frames, the stored artifacts, an event log,
and which owner holds which uploaded model.

Every change of state is one transaction, so a crash at any point leaves a state the runner
resumes from: a job is *prepared* (its keyframes and USD on disk) only once its frame rows
exist, and a frame is done only together with the artifacts it names.

The parts: :mod:`.schema` and :mod:`.migrations` (the tables), :mod:`.database` (the file and
its transactions), :mod:`.rows`, :mod:`.jobs` (made and listed), :mod:`.lifecycle` (a job's
life and its frames), :mod:`.events`, :mod:`.artifacts` (accounting and forgetting) and
:mod:`.assets` (owners' uploads).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .artifacts import Artifacts
from .assets import AssetRecords, AssetRow, AssetUsage
from .database import Database
from .jobs import JobQueries
from .lifecycle import JobLifecycle
from .rows import EventRow, FrameRow, JobRow, NewJob, StoredFrame, Usage, request_digest
from .schema import SCHEMA_VERSION

__all__ = [
    "SCHEMA_VERSION",
    "AssetRecords",
    "AssetRow",
    "AssetUsage",
    "EventRow",
    "FrameRow",
    "JobRow",
    "JobStore",
    "NewJob",
    "StoredFrame",
    "Usage",
    "request_digest",
]


class JobStore(JobQueries, JobLifecycle, Artifacts):
    """All job state, in one SQLite file; safe to share between threads.

    ``assets`` holds the owners' asset records, in the same file.
    """

    def __init__(self, path: Path, size_of: Callable[[str], int]) -> None:
        """Open (or make) the job state at ``path``; see :class:`.database.Database`."""
        database = Database(path, size_of)
        super().__init__(database)
        self.assets = AssetRecords(database)

    def close(self) -> None:
        """Checkpoint the write-ahead log and close the file."""
        self._database.close()
