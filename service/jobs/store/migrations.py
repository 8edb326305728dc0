"""Bringing job state written by an earlier version up to the current schema, in place.

Each upgrade is one transaction, so an interrupted one leaves the file as it was. Schema 0
(arcball-render before admission) kept no request digests, no progress column, no
thumbnails and no table of the stored artifacts' sizes. Schema 2 (before accounts) had no
owners: its jobs and batches become the ``anonymous`` owner's, as jobs made with auth off are,
and its idempotency keys theirs. Schema 3 kept no frame's samples and noise, schema 4 no frame's
version (drafts came with schema 5), schema 5 no job's last event number.

The versions before 5 were SQLite's alone; a PostgreSQL database is made at 6 or later, and
every upgrade from 6 on is written for both backends.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from ...database import Connection, Database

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
    db: Connection,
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


_FROM_2 = [
    "ALTER TABLE batches ADD COLUMN owner TEXT NOT NULL DEFAULT 'anonymous'",
    "ALTER TABLE jobs ADD COLUMN owner TEXT NOT NULL DEFAULT 'anonymous'",
    "ALTER TABLE jobs ADD COLUMN frames_asked INTEGER NOT NULL DEFAULT 0",
    "UPDATE jobs SET frames_asked = frames_total",
    "UPDATE jobs SET idempotency_key = 'anonymous' || char(31) || idempotency_key"
    " WHERE idempotency_key IS NOT NULL",
    "UPDATE batches SET idempotency_key = 'anonymous' || char(31) || idempotency_key"
    " WHERE idempotency_key IS NOT NULL",
]


def _from_2(
    db: Connection,
    digest: Callable[[dict[str, Any]], str],
    size_of: Callable[[str], int],
) -> None:
    for statement in _FROM_2:
        db.execute(statement)


def _from_3(
    db: Connection,
    digest: Callable[[dict[str, Any]], str],
    size_of: Callable[[str], int],
) -> None:
    db.execute("ALTER TABLE frames ADD COLUMN spp INTEGER")
    db.execute("ALTER TABLE frames ADD COLUMN noise REAL")


def _from_4(
    db: Connection,
    digest: Callable[[dict[str, Any]], str],
    size_of: Callable[[str], int],
) -> None:
    db.execute("ALTER TABLE frames ADD COLUMN version TEXT")
    db.execute("UPDATE frames SET version = 'final' WHERE status = 'done'")


def _from_5(
    db: Connection,
    digest: Callable[[dict[str, Any]], str],
    size_of: Callable[[str], int],
) -> None:
    db.execute("ALTER TABLE jobs ADD COLUMN event_seq BIGINT NOT NULL DEFAULT 0")
    db.execute(
        "UPDATE jobs SET event_seq ="
        " (SELECT COALESCE(MAX(seq), 0) FROM events e WHERE e.job_id = jobs.id)"
    )


_UPGRADES = {
    0: (_from_0, 2),
    2: (_from_2, 3),
    3: (_from_3, 4),
    4: (_from_4, 5),
    5: (_from_5, 6),
}


def migrate(
    database: Database,
    version: int,
    digest: Callable[[dict[str, Any]], str],
    size_of: Callable[[str], int],
) -> int:
    """Upgrade ``database`` from schema ``version``; returns the new version.

    ``digest`` hashes a stored request as new ones are hashed; ``size_of`` gives the size in
    bytes of a stored artifact.
    """
    while version in _UPGRADES:
        upgrade, target = _UPGRADES[version]
        with database.transaction("schema") as db:
            upgrade(db, digest, size_of)
            database.set_version(target)
        version = target
    return version
