"""The embedded backend: one SQLite file in WAL mode, a writer at a time."""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import cast

from .base import Connection, Database

__all__ = ["SqliteDatabase"]


class SqliteDatabase(Database):
    """The SQLite file at ``path`` (made when missing); its schema version is ``user_version``.

    A transaction is ``BEGIN IMMEDIATE``: it holds the file's write lock from its start, so
    it needs no other lock, and another process (the token commands) waits up to 30 s for it.
    """

    dialect = "sqlite"
    now = "(julianday('now') - 2440587.5) * 86400.0"

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        connection = sqlite3.connect(
            path, check_same_thread=False, isolation_level=None, timeout=30
        )
        connection.row_factory = sqlite3.Row
        connection.execute("PRAGMA journal_mode=WAL")
        connection.execute("PRAGMA foreign_keys=ON")
        self._sqlite = connection
        super().__init__(cast(Connection, connection), str(path))

    @contextmanager
    def transaction(self, *locks: str) -> Iterator[Connection]:
        with self.lock:
            self._sqlite.execute("BEGIN IMMEDIATE")
            try:
                yield self.connection
            except BaseException:
                self._sqlite.execute("ROLLBACK")
                raise
            self._sqlite.execute("COMMIT")

    def run_script(self, statements: Sequence[str], version: int) -> None:
        with self.transaction():
            for statement in statements:
                self._sqlite.execute(statement)
            self.set_version(version)

    def tables(self) -> set[str]:
        with self.lock:
            rows = self._sqlite.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
            return {row[0] for row in rows}

    def version(self) -> int:
        with self.lock:
            return int(self._sqlite.execute("PRAGMA user_version").fetchone()[0])

    def set_version(self, version: int) -> None:
        self._sqlite.execute(f"PRAGMA user_version = {int(version)}")

    def close(self) -> None:
        """Checkpoint the write-ahead log and close the file."""
        with self.lock:
            self._sqlite.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            self._sqlite.close()
