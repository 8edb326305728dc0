"""Where durable state lives: one SQLite file (the embedded default) or a PostgreSQL server
that several API nodes share, behind one small interface.

The callers write SQL once, with ``?`` placeholders, in the dialect both speak (``ON CONFLICT
DO NOTHING``, ``RETURNING``, ``CASE``); :class:`Database` hides the rest: how a transaction
begins, which locks it takes, and where the schema's version is kept.
"""

from __future__ import annotations

from pathlib import Path

from .base import Connection, Database, DatabaseUnavailableError, Row
from .sqlite import SqliteDatabase

__all__ = [
    "Connection",
    "Database",
    "DatabaseUnavailableError",
    "Row",
    "SqliteDatabase",
    "is_database_url",
    "open_database",
]

_SCHEMES = ("postgresql://", "postgres://")


def is_database_url(spec: str) -> bool:
    """Whether ``spec`` names a PostgreSQL server rather than a file."""
    return spec.startswith(_SCHEMES)


def open_database(spec: str | Path) -> Database:
    """A ``postgresql://USER@HOST:PORT/DB`` server, or else the SQLite file at ``spec``.

    Raises
    ------
    DatabaseUnavailableError
        When the server does not answer (its address and the reason in the message).
    """
    if isinstance(spec, str) and is_database_url(spec):
        from .postgres import PostgresDatabase  # psycopg loads only for a server

        return PostgresDatabase(spec)
    return SqliteDatabase(Path(spec))
