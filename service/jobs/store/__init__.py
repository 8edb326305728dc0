"""Durable job state in SQLite (WAL) or PostgreSQL: jobs, their frames, the stored artifacts,
an event log, and which owner holds which uploaded model.

Every change of state is one transaction, so a crash at any point leaves a state the runner
resumes from: a job is *prepared* (its keyframes and USD on disk) only once its frame rows
exist, and a frame is done only together with the artifacts it names.

The parts: :mod:`.schema` and :mod:`.migrations` (the tables), :mod:`.database` (opening the
state, and what every part works through), :mod:`.rows`, :mod:`.jobs` (made and listed), :mod:`.lifecycle` (a job's
life and its frames), :mod:`.events`, :mod:`.artifacts` (accounting and forgetting) and
:mod:`.assets` (owners' uploads).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ...database import Database, SqliteDatabase
from .artifacts import Artifacts
from .assets import AssetRecords, AssetRow, AssetUsage
from .database import open_job_state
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
    """All job state, in one database; safe to share between threads.

    ``assets`` holds the owners' asset records, in the same database.
    """

    def __init__(self, database: Database | Path, size_of: Callable[[str], int]) -> None:
        """Open (or make) the job state in ``database`` (a path: an SQLite file this store
        opens and closes); see :func:`.database.open_job_state`."""
        self._owned = isinstance(database, Path)
        if isinstance(database, Path):
            database = SqliteDatabase(database)
        open_job_state(database, size_of)
        super().__init__(database)
        self.assets = AssetRecords(database)

    @property
    def database(self) -> Database:
        return self._database

    def close(self) -> None:
        """Close the database when this store opened it."""
        if self._owned:
            self._database.close()
