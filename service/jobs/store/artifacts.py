"""The stored files" accounting: which artifacts frames name, the running total, and
forgetting finished jobs."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from ...database import Connection
from ..models import JobStatus
from .assets import owner_assets
from .database import Tables
from .rows import StoredFrame

__all__ = ["ARTIFACTS", "Artifacts", "count_sizes", "unreferenced"]

#: The lock of every change that adds or forgets artifacts: a digest two jobs share is no
#: one row, so a frame naming it and a delete finding it unnamed must not overlap.
ARTIFACTS = "artifacts"


def count_sizes(db: Connection, frame: StoredFrame) -> None:
    """Count a recorded frame's files among the stored bytes (each digest once)."""
    db.executemany(
        "INSERT INTO artifacts (digest, bytes) VALUES (?, ?) ON CONFLICT DO NOTHING",
        list(frame.sizes.items()),
    )


def unreferenced(db: Connection, digests: set[str]) -> list[str]:
    """Those of ``digests`` that no frame of any job names, sorted."""
    return [
        d
        for d in sorted(digests)
        if db.execute(
            "SELECT 1 FROM frames WHERE exr = ? OR png = ? OR thumb = ? LIMIT 1", (d, d, d)
        ).fetchone()
        is None
    ]


class Artifacts(Tables):
    """What the store holds, as the job state counts it."""

    def referenced_digests(self) -> set[str]:
        """Every artifact digest a frame of any job names."""
        with self._lock:
            rows = self._db.execute("SELECT exr, png, thumb FROM frames").fetchall()
        return {d for row in rows for d in row if d}

    def unreferenced(self, digests: set[str]) -> list[str]:
        """Those of ``digests`` that no frame of any job names, sorted."""
        with self._lock:
            return unreferenced(self._db, digests)

    def oldest_unfinished(self) -> float | None:
        """When the oldest job not yet finished was made (POSIX seconds); None if none."""
        with self._lock:
            row = self._db.execute(
                "SELECT MIN(created_at) FROM jobs WHERE finished_at IS NULL"
            ).fetchone()
        return None if row[0] is None else datetime.fromisoformat(row[0]).timestamp()

    def set_job_file_bytes(self, job_id: str, total: int) -> None:
        """What the job's own files (not its frames) hold in the store now."""
        with self._transaction() as db:
            if db.execute("SELECT 1 FROM jobs WHERE id = ?", (job_id,)).fetchone() is None:
                return
            db.execute(
                "INSERT INTO job_files (job_id, bytes) VALUES (?, ?)"
                " ON CONFLICT (job_id) DO UPDATE SET bytes = excluded.bytes",
                (job_id, total),
            )

    def owner_bytes(self, owner: str) -> tuple[int, int, int]:
        """``(assets, their bytes, bytes of their jobs' own files)`` of ``owner``."""
        with self._lock:
            assets = owner_assets(self._db, owner)
            files = self._db.execute(
                "SELECT COALESCE(SUM(f.bytes), 0) FROM job_files f JOIN jobs j ON j.id = f.job_id"
                " WHERE j.owner = ?",
                (owner,),
            ).fetchone()
        return (*assets, int(files[0]))

    def stored_bytes(self) -> int:
        """Bytes of every artifact the store records."""
        with self._lock:
            return int(self._db.execute("SELECT stored_bytes FROM totals").fetchone()[0])

    def finished_before(self, moment: datetime | None, limit: int = 100) -> list[str]:
        """Finished jobs, oldest first; only those finished before ``moment`` when given."""
        where = "finished_at IS NOT NULL" + (" AND finished_at < ?" if moment else "")
        args: list[Any] = [moment.isoformat()] if moment else []
        with self._lock:
            rows = self._db.execute(
                f"SELECT id FROM jobs WHERE {where} ORDER BY finished_at LIMIT ?", [*args, limit]
            ).fetchall()
        return [r["id"] for r in rows]

    def delete(self, job_id: str) -> list[str] | None:
        """Forget a finished job: its events, frames and the artifacts no other job uses.

        Returns the digests whose files may go, or None when the job is not finished.
        """
        with self._transaction(ARTIFACTS) as db:
            row = db.execute(
                f"SELECT status FROM jobs WHERE id = ?{self._database.for_update}", (job_id,)
            ).fetchone()
            if row is None or not JobStatus(row["status"]).finished:
                return None
            digests = {
                d
                for r in db.execute(
                    "SELECT exr, png, thumb FROM frames WHERE job_id = ?", (job_id,)
                )
                for d in (r["exr"], r["png"], r["thumb"])
                if d
            }
            db.execute("DELETE FROM events WHERE job_id = ?", (job_id,))
            db.execute("DELETE FROM job_files WHERE job_id = ?", (job_id,))
            db.execute("DELETE FROM frames WHERE job_id = ?", (job_id,))
            db.execute("DELETE FROM jobs WHERE id = ?", (job_id,))
            orphans = unreferenced(db, digests)
            db.executemany("DELETE FROM artifacts WHERE digest = ?", [(d,) for d in orphans])
        return orphans
