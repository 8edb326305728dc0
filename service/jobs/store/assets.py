"""Which owner holds which uploaded model, in the job state: a package stored once however
many owners hold it, counted once in the store's running total."""

from __future__ import annotations

import builtins
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from ...database import Connection, Row
from ..models import JobStatus
from .database import Tables
from .rows import utc_now

__all__ = ["ASSETS", "AssetRecords", "AssetRow", "AssetUsage", "owner_assets"]

#: The lock of every change to who holds which package: an owner's quota and a package's
#: last owner span rows that no one row lock covers.
ASSETS = "assets"


@dataclass(frozen=True)
class AssetUsage:
    """An owner's assets, and the store's running total, as an upload is recorded; and
    whether the store holds the package already (another owner's)."""

    count: int
    bytes: int
    store_bytes: int
    package_stored: bool


@dataclass(frozen=True)
class AssetRow:
    """An uploaded model as one owner holds it; ``document`` is what ingesting it found."""

    id: str
    owner: str
    name: str
    document: dict[str, Any]
    created_at: datetime


def _asset_row(row: Row) -> AssetRow:
    return AssetRow(
        row["id"],
        row["owner"],
        row["name"],
        json.loads(row["document"]),
        datetime.fromisoformat(row["created_at"]),
    )


def owner_assets(db: Connection, owner: str) -> tuple[int, int]:
    """How many assets ``owner`` holds, and their packages' bytes."""
    row = db.execute(
        "SELECT COUNT(*), COALESCE(SUM(p.bytes), 0)"
        " FROM assets a JOIN asset_packages p ON p.id = a.id WHERE a.owner = ?",
        (owner,),
    ).fetchone()
    return int(row[0]), int(row[1])


class AssetRecords(Tables):
    """Owners' asset records, beside the jobs in the same database."""

    def add(
        self,
        asset_id: str,
        owner: str,
        name: str,
        document: dict[str, Any],
        check: Callable[[AssetUsage], None] = lambda usage: None,
    ) -> AssetRow | None:
        """Record an owner's asset; the same package uploaded again keeps its first record.

        ``check`` sees the owner's assets and the store's total before a new record is made,
        in the same transaction, and raises to refuse it. None while the package's files are
        being removed (its last owner deleted it): its record would name files about to go.
        """
        with self._transaction(ASSETS) as db:
            if db.execute("SELECT 1 FROM assets_removing WHERE id = ?", (asset_id,)).fetchone():
                return None
            mine = db.execute(
                "SELECT 1 FROM assets WHERE id = ? AND owner = ?", (asset_id, owner)
            ).fetchone()
            if mine is None:
                count, held = owner_assets(db, owner)
                total = db.execute("SELECT stored_bytes FROM totals").fetchone()[0]
                stored = db.execute(
                    "SELECT 1 FROM asset_packages WHERE id = ?", (asset_id,)
                ).fetchone()
                check(AssetUsage(count, held, int(total), stored is not None))
            db.execute(
                "INSERT INTO asset_packages (id, bytes) VALUES (?, ?) ON CONFLICT DO NOTHING",
                (asset_id, int(document.get("bytes", 0))),
            )
            db.execute(
                "INSERT INTO assets (id, owner, name, document, created_at)"
                " VALUES (?, ?, ?, ?, ?) ON CONFLICT DO NOTHING",
                (asset_id, owner, name, json.dumps(document), utc_now()),
            )
        found = self.get(asset_id, owner)
        assert found is not None
        return found

    def get(self, asset_id: str, owner: str | None) -> AssetRow | None:
        """An owner's asset; ``owner`` None: anyone's (the first recorded)."""
        where, args = (
            ("id = ?", [asset_id])
            if owner is None
            else (
                "id = ? AND owner = ?",
                [asset_id, owner],
            )
        )
        with self._lock:
            row = self._db.execute(
                f"SELECT * FROM assets WHERE {where} ORDER BY created_at LIMIT 1", args
            ).fetchone()
        return None if row is None else _asset_row(row)

    def list(self, owner: str | None, limit: int, offset: int) -> tuple[list[AssetRow], int]:
        """An owner's assets (``None``: everyone's), newest first, and how many there are."""
        where, args = ("", []) if owner is None else ("WHERE owner = ?", [owner])
        with self._lock:
            rows = self._db.execute(
                f"SELECT * FROM assets {where} ORDER BY created_at DESC, id LIMIT ? OFFSET ?",
                [*args, limit, offset],
            ).fetchall()
            total = self._db.execute(f"SELECT COUNT(*) FROM assets {where}", args).fetchone()[0]
        return [_asset_row(r) for r in rows], int(total)

    def delete(self, asset_id: str, owner: str) -> tuple[int, bool]:
        """Forget an owner's asset unless a queued or running job of theirs uses it.

        Returns
        -------
        users : int
            Unfinished jobs that use it (nothing was deleted when this is not 0).
        last : bool
            Whether no owner holds the package any more, so its files may go: it is marked
            as being removed until :meth:`removed`, and no one may claim it meanwhile.
        """
        unfinished = [s.value for s in JobStatus if not s.finished]
        with self._transaction(ASSETS) as db:
            users = db.execute(
                "SELECT COUNT(*) FROM jobs WHERE owner = ? AND scene = ? AND status IN"
                f" ({', '.join('?' * len(unfinished))})",
                [owner, f"asset:{asset_id}", *unfinished],
            ).fetchone()[0]
            if users:
                return int(users), False
            db.execute("DELETE FROM assets WHERE id = ? AND owner = ?", (asset_id, owner))
            left = db.execute("SELECT COUNT(*) FROM assets WHERE id = ?", (asset_id,)).fetchone()
            if left[0] == 0:
                db.execute(
                    "INSERT INTO assets_removing (id) VALUES (?) ON CONFLICT DO NOTHING",
                    (asset_id,),
                )
                db.execute("DELETE FROM asset_packages WHERE id = ?", (asset_id,))
        return 0, left[0] == 0

    def set_tags(self, asset_id: str, owner: str, tags: Sequence[str]) -> AssetRow | None:
        """Replace the tags of an owner's asset; None when they hold no such asset."""
        with self._transaction(ASSETS) as db:
            row = db.execute(
                "SELECT document FROM assets WHERE id = ? AND owner = ?", (asset_id, owner)
            ).fetchone()
            if row is None:
                return None
            document = json.loads(row["document"]) | {"tags": tags}
            db.execute(
                "UPDATE assets SET document = ? WHERE id = ? AND owner = ?",
                (json.dumps(document), asset_id, owner),
            )
        return self.get(asset_id, owner)

    def tagged(
        self, owner: str, ids: Sequence[str], tags: Sequence[str]
    ) -> builtins.list[AssetRow]:
        """An owner's assets of these ids and those with any of these tags, oldest first."""
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM assets WHERE owner = ? ORDER BY created_at, id", (owner,)
            ).fetchall()
        found = [_asset_row(r) for r in rows]
        wanted = set(tags)
        return [a for a in found if a.id in ids or wanted & set(a.document.get("tags", []))]

    def removed(self, asset_id: str) -> None:
        """The package's files are gone: it may be uploaded again."""
        with self._transaction(ASSETS) as db:
            db.execute("DELETE FROM assets_removing WHERE id = ?", (asset_id,))
