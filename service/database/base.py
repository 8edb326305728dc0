"""What every backend offers: a connection taking ``?`` placeholders, a lock, transactions."""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator, Sequence
from contextlib import AbstractContextManager
from typing import Any, Protocol

__all__ = ["Connection", "Cursor", "Database", "DatabaseUnavailableError", "Row"]


class DatabaseUnavailableError(RuntimeError):
    """The database did not answer; the change asked for was not made."""


class Row(Protocol):
    """A result row, read by column name or position (``sqlite3.Row`` is one)."""

    def __getitem__(self, key: int | str) -> Any: ...
    def __iter__(self) -> Iterator[Any]: ...
    def keys(self) -> list[str]: ...


class Cursor(Protocol):
    @property
    def rowcount(self) -> int: ...

    def fetchone(self) -> Any: ...
    def fetchall(self) -> list[Any]: ...
    def __iter__(self) -> Iterator[Any]: ...


class Connection(Protocol):
    """``sqlite3.Connection``'s two methods the store uses, with ``?`` placeholders."""

    def execute(self, sql: str, parameters: Sequence[Any] = ()) -> Cursor: ...
    def executemany(self, sql: str, parameters: Iterable[Sequence[Any]]) -> Cursor: ...


class Database(ABC):
    """One connection of this process to the database, shared by its threads under ``lock``.

    Attributes
    ----------
    connection : Connection
        For reads outside a transaction (hold ``lock`` while reading).
    lock : threading.RLock
    dialect : str
        ``"sqlite"`` or ``"postgresql"``, for the few statements that differ.
    shared : bool
        Whether other processes (API nodes) write to it too: their changes are not seen
        through this process's own bookkeeping.
    name : str
        Where it is, for messages (a server's URL without its password).
    now : str
        An SQL expression of the database's clock, in POSIX seconds.
    for_update, skip_locked : str
        What ends a ``SELECT`` in a transaction to lock the rows it reads until the end (and
        to pass over those another transaction holds). SQLite needs neither: one writer at a
        time holds the whole file.
    """

    dialect = ""
    shared = False
    now = ""
    for_update = ""
    skip_locked = ""

    def __init__(self, connection: Connection, name: str) -> None:
        self.connection = connection
        self.lock = threading.RLock()
        self.name = name

    @abstractmethod
    def transaction(self, *locks: str) -> AbstractContextManager[Connection]:
        """The connection inside one transaction, rolled back on an error.

        Each of ``locks`` is held until the end by every process, for changes whose rows no
        one lock covers (a digest that two jobs share, an owner's quota).
        """

    @abstractmethod
    def run_script(self, statements: Sequence[str], version: int) -> None:
        """Run DDL statements and record the schema ``version``, in one transaction, one
        process at a time."""

    @abstractmethod
    def tables(self) -> set[str]:
        """The names of the tables that exist."""

    @abstractmethod
    def version(self) -> int:
        """The schema version recorded (0 if none)."""

    @abstractmethod
    def set_version(self, version: int) -> None:
        """Record the schema version (inside a transaction)."""

    def ping(self) -> None:
        """Ask the database something: raises :class:`DatabaseUnavailableError` when it cannot."""
        with self.lock:
            self.connection.execute("SELECT 1").fetchone()

    @abstractmethod
    def close(self) -> None:
        """End the connection."""
