"""Jobs and batches made (once per idempotency key), found and listed, and an owner"s usage."""

from __future__ import annotations

import json
import uuid
from datetime import datetime
from typing import Any

from ...database import Connection
from ..models import JobKind, JobStatus
from .events import EventLog
from .rows import JOB_COLUMNS, JobRow, NewJob, Usage, request_digest, scoped, utc_now

__all__ = ["JobQueries"]


def _key_lock(key: str | None) -> tuple[str, ...]:
    """The lock that makes two nodes' submissions with one key look and make in turn."""
    return () if key is None else (f"idempotency:{key}",)


class JobQueries(EventLog):
    """Making and finding jobs."""

    def create(
        self,
        request: dict[str, Any],
        kind: JobKind,
        scene: str,
        priority: int,
        idempotency_key: str | None,
        owner: str,
        frames: int,
    ) -> tuple[JobRow, bool]:
        """A new queued job of ``owner``, priced at ``frames``, or the one they already made
        with this idempotency key (and False)."""
        key = None if idempotency_key is None else scoped(owner, idempotency_key)
        with self._transaction(*_key_lock(key)) as db:
            if key is not None:
                row = db.execute("SELECT id FROM jobs WHERE idempotency_key = ?", (key,)).fetchone()
                if row is not None:
                    return self._row_in(db, row["id"]), False
            job = NewJob(request, kind, scene, priority, frames)
            job_id = self._insert_job(db, job, key, None, owner)
            # Read in the same transaction: after it, a leader may already have started it.
            return self._row_in(db, job_id), True

    @staticmethod
    def _row_in(db: Connection, job_id: str) -> JobRow:
        row = db.execute(f"SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return JobRow.model_validate(dict(row))

    def _insert_job(
        self,
        db: Connection,
        job: NewJob,
        idempotency_key: str | None,
        batch_id: str | None,
        owner: str,
    ) -> str:
        job_id = uuid.uuid4().hex
        now = utc_now()
        db.execute(
            "INSERT INTO jobs (id, kind, status, scene, priority, request, request_sha256,"
            " idempotency_key, activity, created_at, updated_at, batch_id, owner, frames_asked)"
            " VALUES (?, ?, 'queued', ?, ?, ?, ?, ?, 'waiting in the queue', ?, ?, ?, ?, ?)",
            (
                job_id,
                job.kind.value,
                job.scene,
                job.priority,
                json.dumps(job.request),
                request_digest(job.request),
                idempotency_key,
                now,
                now,
                batch_id,
                owner,
                job.frames,
            ),
        )
        self._event(db, job_id, "status", {"status": "queued"})
        return job_id

    def by_idempotency_key(self, key: str, owner: str) -> tuple[JobRow, str] | None:
        """The job ``owner`` made with this key and its request's digest, or None."""
        with self._lock:
            row = self._db.execute(
                "SELECT id, request_sha256 FROM jobs WHERE idempotency_key = ?",
                (scoped(owner, key),),
            ).fetchone()
        return None if row is None else (self._get(row["id"]), row["request_sha256"])

    def create_batch(
        self,
        request: dict[str, Any],
        jobs: list[NewJob],
        idempotency_key: str | None,
        owner: str,
    ) -> tuple[str, bool]:
        """A batch of ``owner``'s turntable jobs made at once, or the one they already made
        with this key. Returns its id and whether it is new."""
        key = None if idempotency_key is None else scoped(owner, idempotency_key)
        with self._transaction(*_key_lock(key)) as db:
            if key is not None:
                row = db.execute(
                    "SELECT id FROM batches WHERE idempotency_key = ?", (key,)
                ).fetchone()
                if row is not None:
                    return row["id"], False
            batch_id = uuid.uuid4().hex
            db.execute(
                "INSERT INTO batches (id, idempotency_key, request, request_sha256, created_at,"
                " owner) VALUES (?, ?, ?, ?, ?, ?)",
                (batch_id, key, json.dumps(request), request_digest(request), utc_now(), owner),
            )
            for job in jobs:
                self._insert_job(db, job, None, batch_id, owner)
        return batch_id, True

    def batch_by_idempotency_key(self, key: str, owner: str) -> tuple[str, str] | None:
        """The batch ``owner`` made with this key and its request's digest, or None."""
        with self._lock:
            row = self._db.execute(
                "SELECT id, request_sha256 FROM batches WHERE idempotency_key = ?",
                (scoped(owner, key),),
            ).fetchone()
        return None if row is None else (row["id"], row["request_sha256"])

    def batch(self, batch_id: str, owner: str | None = None) -> list[JobRow] | None:
        """A batch's jobs in the order they were made; None if unknown, or not ``owner``'s
        (None: anyone's). Both are one indexed lookup, so neither answers sooner."""
        with self._lock:
            row = self._db.execute(
                "SELECT 1 FROM batches WHERE id = ? AND owner = COALESCE(?, owner)",
                (batch_id, owner),
            ).fetchone()
            if row is None:
                return None
            return self._select("WHERE batch_id = ?", [batch_id], "ORDER BY rowid")

    def list_batches(
        self, owner: str | None, limit: int, offset: int
    ) -> tuple[list[tuple[str, list[JobRow]]], int]:
        """A page of batches (``owner``'s, or everyone's), newest first, each with its jobs,
        and how many in all."""
        with self._lock:
            where, args = ("WHERE owner = ?", [owner]) if owner is not None else ("", [])
            total = self._db.execute(f"SELECT COUNT(*) FROM batches {where}", args).fetchone()[0]
            ids = [
                row["id"]
                for row in self._db.execute(
                    f"SELECT id FROM batches {where} ORDER BY created_at DESC LIMIT ? OFFSET ?",
                    [*args, limit, offset],
                ).fetchall()
            ]
        return [(i, self._select("WHERE batch_id = ?", [i], "ORDER BY rowid")) for i in ids], int(
            total
        )

    def request(self, job_id: str) -> dict[str, Any]:
        """The request a job was made from, as submitted (decoded only here, for the runner)."""
        with self._lock:
            row = self._db.execute("SELECT request FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return dict(json.loads(row["request"]))

    def list_jobs(
        self, status: JobStatus | None, limit: int, offset: int, owner: str | None = None
    ) -> tuple[list[JobRow], int]:
        """A page of jobs (``owner``'s, or everyone's), newest first, and how many in all."""
        terms = [("status = ?", status.value if status else None), ("owner = ?", owner)]
        chosen = [(term, value) for term, value in terms if value is not None]
        where = "WHERE " + " AND ".join(t for t, _ in chosen) if chosen else ""
        args: list[Any] = [v for _, v in chosen]
        with self._lock:
            total = self._db.execute(f"SELECT COUNT(*) FROM jobs {where}", args).fetchone()[0]
            rows = self._select(
                where, [*args, limit, offset], "ORDER BY created_at DESC LIMIT ? OFFSET ?"
            )
        return rows, int(total)

    def changed_since(self, owner: str | None, since: str, limit: int = 200) -> list[JobRow]:
        """Jobs (``owner``'s, or everyone's) changed at ``since`` (an ISO time) or later,
        the longest unchanged first: what a stream of many jobs sends next."""
        terms = "WHERE updated_at >= ?" + (" AND owner = ?" if owner is not None else "")
        args = [since, *([owner] if owner is not None else []), limit]
        return self._select(terms, args, "ORDER BY updated_at LIMIT ?")

    def count_by_status(self) -> dict[JobStatus, int]:
        """How many jobs there are of each status (those of none left out)."""
        with self._lock:
            rows = self._db.execute("SELECT status, COUNT(*) FROM jobs GROUP BY status").fetchall()
        return {JobStatus(status): int(count) for status, count in rows}

    def ping(self) -> None:
        """Ask the database something: raises when it cannot answer."""
        self._database.ping()

    def count(self, status: JobStatus) -> int:
        """Jobs of one status."""
        with self._lock:
            return int(
                self._db.execute(
                    "SELECT COUNT(*) FROM jobs WHERE status = ?", (status.value,)
                ).fetchone()[0]
            )

    def usage(self, owner: str, since: datetime) -> Usage:
        """What ``owner`` has queued and running, and the frames of the jobs they made since
        ``since``."""
        with self._lock:
            row = self._db.execute(
                "SELECT SUM(CASE WHEN status = 'queued' THEN 1 ELSE 0 END) AS queued,"
                " SUM(CASE WHEN status = 'running' THEN 1 ELSE 0 END) AS running,"
                " SUM(CASE WHEN created_at >= ? THEN frames_asked ELSE 0 END) AS frames,"
                " MIN(CASE WHEN created_at >= ? THEN created_at END) AS oldest"
                " FROM jobs WHERE owner = ?",
                (since.isoformat(), since.isoformat(), owner),
            ).fetchone()
        oldest = None if row["oldest"] is None else datetime.fromisoformat(row["oldest"])
        return Usage(
            int(row["queued"] or 0), int(row["running"] or 0), int(row["frames"] or 0), oldest
        )
