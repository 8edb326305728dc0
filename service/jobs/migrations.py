"""Bringing job state written by an earlier version up to the current schema, in place.

Each upgrade is one transaction, so an interrupted one leaves the file as it was. Schema 0
(arcball-render before admission) kept no request digests, no progress column, no
thumbnails and no table of the stored artifacts' sizes.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Callable
from typing import Any

__all__ = ["migrate"]

_FROM_0 = [
    "ALTER TABLE batches ADD COLUMN request_sha256 TEXT NOT NULL DEFAULT ''",
    "ALTER TABLE jobs ADD COLUMN request_sha256 TEXT NOT NULL DEFAULT ''",
    "ALTER TABLE jobs ADD COLUMN prepared INTEGER NOT NULL DEFAULT 0",
    "ALTER TABLE jobs ADD COLUMN frames_done INTEGER NOT NULL DEFAULT 0",
    "ALTER TABLE jobs ADD COLUMN finished_at TEXT",
    "ALTER TABLE frames ADD COLUMN thumb TEXT",
    "CREATE TABLE artifacts (digest TEXT PRIMARY KEY, bytes INTEGER NOT NULL)",
    """UPDATE jobs SET
        prepared = frames_total > 0,
        frames_done = (SELECT COUNT(*) FROM frames f WHERE f.job_id = jobs.id AND f.status = 'done'),
        finished_at = CASE WHEN status IN ('succeeded', 'failed', 'canceled') THEN updated_at END""",
]


def _from_0(
    db: sqlite3.Connection,
    digest: Callable[[dict[str, Any]], str],
    size_of: Callable[[str], int],
) -> None:
    for statement in _FROM_0:
        db.execute(statement)
    for table in ("jobs", "batches"):
        rows = db.execute(f"SELECT id, request FROM {table}").fetchall()
        db.executemany(
            f"UPDATE {table} SET request_sha256 = ? WHERE id = ?",
            [(digest(json.loads(request)), row_id) for row_id, request in rows],
        )
    stored = {d for row in db.execute("SELECT exr, png FROM frames") for d in row if d}
    db.executemany(
        "INSERT INTO artifacts (digest, bytes) VALUES (?, ?)", [(d, size_of(d)) for d in stored]
    )


def migrate(
    db: sqlite3.Connection,
    version: int,
    digest: Callable[[dict[str, Any]], str],
    size_of: Callable[[str], int],
) -> int:
    """Upgrade ``db`` (in autocommit mode) from schema ``version``; returns the new version.

    ``digest`` hashes a stored request as new ones are hashed; ``size_of`` gives the size in
    bytes of a stored artifact.
    """
    if version != 0:
        return version
    db.execute("BEGIN IMMEDIATE")
    try:
        _from_0(db, digest, size_of)
        db.execute("PRAGMA user_version = 2")
    except BaseException:
        db.execute("ROLLBACK")
        raise
    db.execute("COMMIT")
    return 2
