"""The job state's database, brought to the current schema once, and what every part of the
store works through: its connection, its lock and its transactions."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from typing import Any

from ...database import Connection, Database
from .migrations import migrate
from .rows import JOB_COLUMNS, JobRow, request_digest
from .schema import SCHEMA_VERSION, statements

__all__ = ["JobTables", "Tables", "open_job_state"]


def open_job_state(database: Database, size_of: Callable[[str], int]) -> None:
    """Make the job state's tables in ``database``, upgrading those an earlier version wrote.

    ``size_of`` gives a stored artifact's size, for an upgrade from a version that did not
    record it: required, so that no upgrade can count the store as empty by forgetting it.

    Raises
    ------
    RuntimeError
        When a newer version wrote the state.
    """
    version = database.version()
    if "jobs" in database.tables():
        version = migrate(database, version, request_digest, size_of)
        if version != SCHEMA_VERSION:
            raise RuntimeError(
                f"{database.name} holds job state of schema {version}, newer than this "
                f"version's {SCHEMA_VERSION}: upgrade arcball-render, or use a new database"
            )
    database.run_script([*statements(database.dialect)], SCHEMA_VERSION)


class Tables:
    """What every part of the job store works through: the database and its lock."""

    def __init__(self, database: Database) -> None:
        self._database = database
        self._db = database.connection
        self._lock = database.lock

    def _transaction(self, *locks: str) -> AbstractContextManager[Connection]:
        return self._database.transaction(*locks)


class JobTables(Tables):
    """Tables whose methods answer with job rows."""

    def _select(self, where: str, args: Sequence[Any], tail: str = "") -> list[JobRow]:
        with self._lock:
            rows = self._db.execute(
                f"SELECT {JOB_COLUMNS} FROM jobs {where} {tail}", list(args)
            ).fetchall()
        return [JobRow.model_validate(dict(row)) for row in rows]

    def get(self, job_id: str) -> JobRow | None:
        """One job, or None."""
        rows = self._select("WHERE id = ?", [job_id])
        return rows[0] if rows else None

    def _get(self, job_id: str) -> JobRow:
        job = self.get(job_id)
        assert job is not None
        return job

    @staticmethod
    def _row(db: Connection, job_id: str) -> JobRow:
        """One job as the transaction ``db`` sees it: the state it made, which a runner may
        change the moment it commits."""
        row = db.execute(f"SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?", (job_id,)).fetchone()
        assert row is not None
        return JobRow.model_validate(dict(row))
