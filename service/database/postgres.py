"""The shared backend: a PostgreSQL server (psycopg 3) that every API node talks to.

Each process keeps one connection in autocommit mode and makes it again when it breaks, so a
node rides out the server's restart or a cut link: meanwhile each use raises
:class:`.DatabaseUnavailableError` at once (no wait longer than the connect timeout), which the API
answers with 503.
"""

from __future__ import annotations

import functools
import time
import zlib
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any
from urllib.parse import urlsplit, urlunsplit

import psycopg
from psycopg.rows import RowMaker

from .base import Connection, Cursor, Database, DatabaseUnavailableError

__all__ = ["PostgresDatabase"]

#: A dead link or server is given up on within seconds, not the kernel's minutes.
_CONNECT: dict[str, Any] = {
    "connect_timeout": 3,
    "keepalives": 1,
    "keepalives_idle": 5,
    "keepalives_interval": 1,
    "keepalives_count": 3,
    "tcp_user_timeout": 5000,
    # A statement waiting on a lock that a stalled node holds gives up rather than hang.
    "options": "-c statement_timeout=30s -c idle_in_transaction_session_timeout=30s",
}
#: After a failed connect, how long uses fail at once before the next try.
_RECONNECT_AFTER_S = 1.0


class _Row(tuple[Any, ...]):
    """A row read by position or by column name, as ``sqlite3.Row`` is."""

    _index: dict[str, int]

    def __getitem__(self, key: Any) -> Any:
        if isinstance(key, str):
            key = self._index[key]
        return tuple.__getitem__(self, key)

    def keys(self) -> list[str]:
        return list(self._index)


def _rows(cursor: psycopg.Cursor[Any]) -> RowMaker[_Row]:
    index = {column.name: i for i, column in enumerate(cursor.description or ())}

    def make(values: Sequence[Any]) -> _Row:
        row = _Row(values)
        row._index = index
        return row

    return make


@functools.lru_cache(maxsize=512)
def _placeholders(sql: str) -> str:
    """``?`` → ``%s``, the one difference of the store's SQL that needs rewriting."""
    return sql.replace("%", "%%").replace("?", "%s")


def _lock_key(name: str) -> int:
    """A stable advisory-lock key for ``name``, the same in every process."""
    return zlib.crc32(f"arcball-render:{name}".encode())


def _without_password(url: str) -> str:
    parts = urlsplit(url)
    if parts.password is None:
        return url
    host = parts.hostname or ""
    netloc = f"{parts.username}@{host}" + (f":{parts.port}" if parts.port else "")
    return urlunsplit(parts._replace(netloc=netloc))


class _Connection:
    """The process's connection, made again when it has broken; ``?`` placeholders."""

    def __init__(self, url: str, name: str) -> None:
        self._url = url
        self._name = name
        self._connection: psycopg.Connection[_Row] | None = None
        self._failed_at = -1e9

    def live(self) -> psycopg.Connection[_Row]:
        connection = self._connection
        if connection is not None and not connection.closed and not connection.broken:
            return connection
        if time.monotonic() - self._failed_at < _RECONNECT_AFTER_S:
            raise DatabaseUnavailableError(f"the database {self._name} does not answer")
        try:
            self._connection = psycopg.connect(
                self._url, autocommit=True, row_factory=_rows, **_CONNECT
            )
        except psycopg.Error as error:
            self._failed_at = time.monotonic()
            reason = str(error).strip().splitlines()[-1] if str(error).strip() else "no answer"
            raise DatabaseUnavailableError(
                f"the database {self._name} does not answer: {reason}"
            ) from None
        return self._connection

    def execute(self, sql: str, parameters: Sequence[Any] = ()) -> Cursor:
        try:
            if not parameters:  # psycopg reads no placeholders then: the SQL goes as written
                return self.live().execute(sql)
            return self.live().execute(_placeholders(sql), parameters)
        except psycopg.OperationalError as error:
            raise DatabaseUnavailableError(f"the database {self._name}: {error}") from error

    def executemany(self, sql: str, parameters: Iterable[Sequence[Any]]) -> Cursor:
        try:
            cursor = self.live().cursor()
            cursor.executemany(_placeholders(sql), list(parameters))
            return cursor
        except psycopg.OperationalError as error:
            raise DatabaseUnavailableError(f"the database {self._name}: {error}") from error

    def close(self) -> None:
        if self._connection is not None:
            self._connection.close()


class PostgresDatabase(Database):
    """A PostgreSQL database at ``url``; its schema version is a one-row table.

    Raises
    ------
    DatabaseUnavailableError
        When it does not answer at once.
    """

    dialect = "postgresql"
    now = "EXTRACT(EPOCH FROM clock_timestamp())"
    shared = True
    for_update = " FOR UPDATE"
    skip_locked = " FOR UPDATE SKIP LOCKED"

    def __init__(self, url: str) -> None:
        name = _without_password(url)
        self._pg = _Connection(url, name)
        super().__init__(self._pg, name)
        with self.lock:
            self._pg.live()

    @contextmanager
    def transaction(self, *locks: str) -> Iterator[Connection]:
        with self.lock:
            try:
                with self._pg.live().transaction():
                    for name in sorted(locks):  # one order everywhere: no deadlock between them
                        self._pg.execute("SELECT pg_advisory_xact_lock(?)", (_lock_key(name),))
                    yield self.connection
            except psycopg.OperationalError as error:
                raise DatabaseUnavailableError(f"the database {self.name}: {error}") from error

    def run_script(self, statements: Sequence[str], version: int) -> None:
        # Two nodes starting at once would race to make the same tables.
        with self.transaction("schema"):
            for statement in statements:
                self._pg.live().execute(statement)
            self.set_version(version)

    def tables(self) -> set[str]:
        with self.lock:
            rows = self._pg.execute(
                "SELECT tablename FROM pg_tables WHERE schemaname = current_schema()"
            )
            return {row[0] for row in rows}

    def version(self) -> int:
        with self.lock:
            if "schema_version" not in self.tables():
                return 0
            row = self._pg.execute("SELECT version FROM schema_version").fetchone()
            return 0 if row is None else int(row[0])

    def set_version(self, version: int) -> None:
        self._pg.execute("CREATE TABLE IF NOT EXISTS schema_version (version BIGINT NOT NULL)")
        self._pg.execute("DELETE FROM schema_version")
        self._pg.execute("INSERT INTO schema_version (version) VALUES (?)", (int(version),))

    def close(self) -> None:
        with self.lock:
            self._pg.close()
