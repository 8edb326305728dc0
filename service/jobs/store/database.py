"""The job state's SQLite file (WAL): opened and upgraded once, shared by every part of the
store under one lock, each change of state one transaction."""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from typing import Any

from .migrations import migrate
from .rows import JOB_COLUMNS, JobRow, request_digest
from .schema import SCHEMA, SCHEMA_VERSION

__all__ = ["Database", "JobTables", "Tables"]


class Database:
    """One SQLite file, its lock, and transactions over it; safe to share between threads."""

    def __init__(self, path: Path, size_of: Callable[[str], int]) -> None:
        """Open (or make) the job state at ``path``, upgrading one an earlier version wrote.

        ``size_of`` gives a stored artifact's size, for an upgrade from a version that did not
        record it: required, so that no upgrade can count the store as empty by forgetting it.
        """
        path.parent.mkdir(parents=True, exist_ok=True)
        self.connection = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self.connection.row_factory = sqlite3.Row
        self.lock = threading.RLock()
        db = self.connection
        with self.lock:
            version = db.execute("PRAGMA user_version").fetchone()[0]
            made = db.execute(
                "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'jobs'"
            ).fetchone()
            if made:
                version = migrate(db, version, request_digest, size_of)
            if made and version != SCHEMA_VERSION:
                raise RuntimeError(
                    f"{path} holds job state of schema {version}, newer than this version's "
                    f"{SCHEMA_VERSION}: upgrade arcball-render, or serve from a new --data-dir"
                )
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA foreign_keys=ON")
            db.executescript(SCHEMA)
            db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def close(self) -> None:
        """Checkpoint the write-ahead log and close the file."""
        with self.lock:
            self.connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            self.connection.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """The connection, inside ``BEGIN IMMEDIATE`` … ``COMMIT`` (rolled back on an error)."""
        with self.lock:
            self.connection.execute("BEGIN IMMEDIATE")
            try:
                yield self.connection
            except BaseException:
                self.connection.execute("ROLLBACK")
                raise
            self.connection.execute("COMMIT")


class Tables:
    """What every part of the job store works through: the database and its lock."""

    def __init__(self, database: Database) -> None:
        self._database = database
        self._db = database.connection
        self._lock = database.lock

    def _transaction(self) -> AbstractContextManager[sqlite3.Connection]:
        return self._database.transaction()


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
