"""Durable job state in SQLite (WAL): jobs, their frames, and an event log per job."""

from __future__ import annotations

import json
import sqlite3
import threading
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .models import JobKind, JobStatus

__all__ = ["EventRow", "FrameRow", "JobRow", "JobStore"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS batches (
    id TEXT PRIMARY KEY,
    idempotency_key TEXT UNIQUE,
    request TEXT NOT NULL,
    created_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    status TEXT NOT NULL,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    scene TEXT NOT NULL,
    priority INTEGER NOT NULL,
    request TEXT NOT NULL,
    idempotency_key TEXT UNIQUE,
    frames_total INTEGER NOT NULL DEFAULT 0,
    activity TEXT NOT NULL DEFAULT '',
    error TEXT,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL,
    batch_id TEXT REFERENCES batches(id)
);
CREATE INDEX IF NOT EXISTS jobs_queue ON jobs (status, priority DESC, created_at);
CREATE TABLE IF NOT EXISTS frames (
    job_id TEXT NOT NULL REFERENCES jobs(id),
    idx INTEGER NOT NULL,
    status TEXT NOT NULL,
    attempts INTEGER NOT NULL DEFAULT 0,
    exr TEXT,
    png TEXT,
    error TEXT,
    PRIMARY KEY (job_id, idx)
);
CREATE TABLE IF NOT EXISTS events (
    job_id TEXT NOT NULL REFERENCES jobs(id),
    seq INTEGER NOT NULL,
    type TEXT NOT NULL,
    data TEXT NOT NULL,
    PRIMARY KEY (job_id, seq)
);
"""


def _now() -> str:
    return datetime.now(UTC).isoformat()


@dataclass(frozen=True)
class JobRow:
    id: str
    kind: JobKind
    status: JobStatus
    cancel_requested: bool
    scene: str
    priority: int
    request: dict[str, Any]
    frames_total: int
    frames_done: int
    activity: str
    error: str | None
    created_at: datetime
    updated_at: datetime


@dataclass(frozen=True)
class FrameRow:
    index: int
    status: str
    attempts: int
    exr: str | None
    png: str | None
    error: str | None


@dataclass(frozen=True)
class EventRow:
    seq: int
    type: str
    data: dict[str, Any]


class JobStore:
    """All job state, in one SQLite file; safe to share between threads."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._lock = threading.RLock()
        with self._lock:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA foreign_keys=ON")
            self._db.executescript(_SCHEMA)

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")

    def _job(self, row: sqlite3.Row) -> JobRow:
        done = self._db.execute(
            "SELECT COUNT(*) FROM frames WHERE job_id = ? AND status = 'done'", (row["id"],)
        ).fetchone()[0]
        return JobRow(
            id=row["id"],
            kind=JobKind(row["kind"]),
            status=JobStatus(row["status"]),
            cancel_requested=bool(row["cancel_requested"]),
            scene=row["scene"],
            priority=row["priority"],
            request=json.loads(row["request"]),
            frames_total=row["frames_total"],
            frames_done=done,
            activity=row["activity"],
            error=row["error"],
            created_at=datetime.fromisoformat(row["created_at"]),
            updated_at=datetime.fromisoformat(row["updated_at"]),
        )

    def create(
        self,
        request: dict[str, Any],
        kind: JobKind,
        scene: str,
        priority: int,
        idempotency_key: str | None,
    ) -> tuple[JobRow, bool]:
        """A new queued job, or the one already made with this idempotency key (and False)."""
        with self._transaction() as db:
            if idempotency_key is not None:
                row = db.execute(
                    "SELECT * FROM jobs WHERE idempotency_key = ?", (idempotency_key,)
                ).fetchone()
                if row is not None:
                    return self._job(row), False
            job_id = self._insert_job(db, request, kind, scene, priority, idempotency_key, None)
        job = self.get(job_id)
        assert job is not None
        return job, True

    def _insert_job(
        self,
        db: sqlite3.Connection,
        request: dict[str, Any],
        kind: JobKind,
        scene: str,
        priority: int,
        idempotency_key: str | None,
        batch_id: str | None,
    ) -> str:
        job_id = uuid.uuid4().hex
        now = _now()
        db.execute(
            "INSERT INTO jobs (id, kind, status, scene, priority, request, idempotency_key, activity,"
            " created_at, updated_at, batch_id) VALUES (?, ?, 'queued', ?, ?, ?, ?, 'waiting in the queue', ?, ?, ?)",
            (
                job_id,
                kind.value,
                scene,
                priority,
                json.dumps(request),
                idempotency_key,
                now,
                now,
                batch_id,
            ),
        )
        self._event(db, job_id, "status", {"status": "queued"})
        return job_id

    def create_batch(
        self,
        request: dict[str, Any],
        jobs: list[tuple[dict[str, Any], str, int]],
        idempotency_key: str | None,
    ) -> tuple[str, dict[str, Any], bool]:
        """A batch of turntable jobs ``(request, scene, priority)`` made at once, or the one
        already made with this key. Returns its id, its request and whether it is new."""
        with self._transaction() as db:
            if idempotency_key is not None:
                row = db.execute(
                    "SELECT * FROM batches WHERE idempotency_key = ?", (idempotency_key,)
                ).fetchone()
                if row is not None:
                    return row["id"], json.loads(row["request"]), False
            batch_id = uuid.uuid4().hex
            db.execute(
                "INSERT INTO batches (id, idempotency_key, request, created_at) VALUES (?, ?, ?, ?)",
                (batch_id, idempotency_key, json.dumps(request), _now()),
            )
            for job_request, scene, priority in jobs:
                self._insert_job(
                    db, job_request, JobKind.turntable, scene, priority, None, batch_id
                )
        return batch_id, request, True

    def batch_jobs(self, batch_id: str) -> list[JobRow] | None:
        """The jobs of a batch in the order they were made; None for an unknown batch."""
        with self._lock:
            if (
                self._db.execute("SELECT 1 FROM batches WHERE id = ?", (batch_id,)).fetchone()
                is None
            ):
                return None
            rows = self._db.execute(
                "SELECT * FROM jobs WHERE batch_id = ? ORDER BY rowid", (batch_id,)
            ).fetchall()
            return [self._job(r) for r in rows]

    def get(self, job_id: str) -> JobRow | None:
        with self._lock:
            row = self._db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
            return None if row is None else self._job(row)

    def list_jobs(
        self, status: JobStatus | None, limit: int, offset: int
    ) -> tuple[list[JobRow], int]:
        where, args = ("WHERE status = ?", [status.value]) if status else ("", [])
        with self._lock:
            total = self._db.execute(f"SELECT COUNT(*) FROM jobs {where}", args).fetchone()[0]
            rows = self._db.execute(
                f"SELECT * FROM jobs {where} ORDER BY created_at DESC LIMIT ? OFFSET ?",
                [*args, limit, offset],
            ).fetchall()
            return [self._job(r) for r in rows], total

    def count(self, status: JobStatus) -> int:
        with self._lock:
            return int(
                self._db.execute(
                    "SELECT COUNT(*) FROM jobs WHERE status = ?", (status.value,)
                ).fetchone()[0]
            )

    def next_queued(self) -> JobRow | None:
        """Take the queued job of highest priority (oldest first) and mark it running."""
        with self._transaction() as db:
            row = db.execute(
                "SELECT * FROM jobs WHERE status = 'queued' ORDER BY priority DESC, created_at LIMIT 1"
            ).fetchone()
            if row is None:
                return None
            db.execute(
                "UPDATE jobs SET status = 'running', activity = 'starting', updated_at = ? WHERE id = ?",
                (_now(), row["id"]),
            )
            self._event(db, row["id"], "status", {"status": "running"})
        return self.get(row["id"])

    def requeue_running(self) -> int:
        """After a restart: jobs that were running go back to the queue. Returns how many."""
        with self._transaction() as db:
            ids = [
                r["id"]
                for r in db.execute("SELECT id FROM jobs WHERE status = 'running'").fetchall()
            ]
            for job_id in ids:
                db.execute(
                    "UPDATE jobs SET status = 'queued', activity = 'requeued after a restart', updated_at = ? WHERE id = ?",
                    (_now(), job_id),
                )
                self._event(db, job_id, "status", {"status": "queued", "reason": "restart"})
        return len(ids)

    def set_frames(self, job_id: str, count: int) -> None:
        with self._transaction() as db:
            db.execute(
                "UPDATE jobs SET frames_total = ?, updated_at = ? WHERE id = ?",
                (count, _now(), job_id),
            )
            db.executemany(
                "INSERT OR IGNORE INTO frames (job_id, idx, status) VALUES (?, ?, 'pending')",
                [(job_id, i) for i in range(count)],
            )

    def frames(self, job_id: str) -> list[FrameRow]:
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM frames WHERE job_id = ? ORDER BY idx", (job_id,)
            ).fetchall()
        return [
            FrameRow(r["idx"], r["status"], r["attempts"], r["exr"], r["png"], r["error"])
            for r in rows
        ]

    def referenced_digests(self) -> set[str]:
        """Every artifact digest a frame of any job points to."""
        with self._lock:
            rows = self._db.execute("SELECT exr, png FROM frames WHERE exr IS NOT NULL").fetchall()
        return {d for row in rows for d in (row["exr"], row["png"]) if d}

    def frame_started(self, job_id: str, indices: list[int]) -> None:
        with self._transaction() as db:
            db.executemany(
                "UPDATE frames SET status = 'running', attempts = attempts + 1 WHERE job_id = ? AND idx = ?",
                [(job_id, i) for i in indices],
            )

    def frame_done(self, job_id: str, index: int, exr: str, png: str | None) -> None:
        with self._transaction() as db:
            db.execute(
                "UPDATE frames SET status = 'done', exr = ?, png = ?, error = NULL WHERE job_id = ? AND idx = ?",
                (exr, png, job_id, index),
            )
            done = db.execute(
                "SELECT COUNT(*) FROM frames WHERE job_id = ? AND status = 'done'", (job_id,)
            ).fetchone()[0]
            total = db.execute("SELECT frames_total FROM jobs WHERE id = ?", (job_id,)).fetchone()[
                0
            ]
            db.execute(
                "UPDATE jobs SET activity = ?, updated_at = ? WHERE id = ?",
                (f"rendered {done}/{total} frames", _now(), job_id),
            )
            self._event(
                db, job_id, "progress", {"frame": index, "frames_done": done, "frames_total": total}
            )

    def frame_failed(self, job_id: str, indices: list[int], error: str) -> None:
        with self._transaction() as db:
            db.executemany(
                "UPDATE frames SET status = 'failed', error = ? WHERE job_id = ? AND idx = ?",
                [(error, job_id, i) for i in indices],
            )
            self._event(db, job_id, "frame-error", {"frames": indices, "error": error})

    def reset_failed_frames(self, job_id: str) -> int:
        with self._transaction() as db:
            return db.execute(
                "UPDATE frames SET status = 'pending' WHERE job_id = ? AND status != 'done'",
                (job_id,),
            ).rowcount

    def set_activity(self, job_id: str, activity: str) -> None:
        with self._transaction() as db:
            db.execute(
                "UPDATE jobs SET activity = ?, updated_at = ? WHERE id = ?",
                (activity, _now(), job_id),
            )
            self._event(db, job_id, "activity", {"activity": activity})

    def finish(self, job_id: str, status: JobStatus, error: str | None = None) -> None:
        with self._transaction() as db:
            db.execute(
                "UPDATE jobs SET status = ?, error = ?, activity = ?, updated_at = ? WHERE id = ?",
                (status.value, error, status.value, _now(), job_id),
            )
            self._event(
                db,
                job_id,
                "status",
                {"status": status.value, **({"error": error} if error else {})},
            )

    def request_cancel(self, job_id: str) -> JobRow | None:
        """Cancel a queued job at once; ask a running one to stop. None if it has finished."""
        with self._transaction() as db:
            row = db.execute("SELECT status FROM jobs WHERE id = ?", (job_id,)).fetchone()
            if row is None or JobStatus(row["status"]).finished:
                return None
            if row["status"] == "queued":
                db.execute(
                    "UPDATE jobs SET status = 'canceled', activity = 'canceled', updated_at = ? WHERE id = ?",
                    (_now(), job_id),
                )
                self._event(db, job_id, "status", {"status": "canceled"})
            else:
                db.execute(
                    "UPDATE jobs SET cancel_requested = 1, activity = 'cancel requested', updated_at = ? WHERE id = ?",
                    (_now(), job_id),
                )
                self._event(db, job_id, "activity", {"activity": "cancel requested"})
        return self.get(job_id)

    def set_priority(self, job_id: str, priority: int) -> JobRow | None:
        """Change a queued job's priority; None if it is no longer queued."""
        with self._transaction() as db:
            changed = db.execute(
                "UPDATE jobs SET priority = ?, updated_at = ? WHERE id = ? AND status = 'queued'",
                (priority, _now(), job_id),
            ).rowcount
        return self.get(job_id) if changed else None

    def requeue(self, job_id: str) -> None:
        with self._transaction() as db:
            db.execute(
                "UPDATE jobs SET status = 'queued', cancel_requested = 0, error = NULL, activity = 'retrying', updated_at = ? WHERE id = ?",
                (_now(), job_id),
            )
            db.execute(
                "UPDATE frames SET status = 'pending' WHERE job_id = ? AND status != 'done'",
                (job_id,),
            )
            self._event(db, job_id, "status", {"status": "queued", "reason": "retry"})

    def events_after(self, job_id: str, seq: int) -> list[EventRow]:
        with self._lock:
            rows = self._db.execute(
                "SELECT seq, type, data FROM events WHERE job_id = ? AND seq > ? ORDER BY seq",
                (job_id, seq),
            ).fetchall()
        return [EventRow(r["seq"], r["type"], json.loads(r["data"])) for r in rows]

    @staticmethod
    def _event(db: sqlite3.Connection, job_id: str, kind: str, data: dict[str, Any]) -> None:
        seq = db.execute(
            "SELECT COALESCE(MAX(seq), 0) + 1 FROM events WHERE job_id = ?", (job_id,)
        ).fetchone()[0]
        db.execute(
            "INSERT INTO events (job_id, seq, type, data) VALUES (?, ?, ?, ?)",
            (job_id, seq, kind, json.dumps(data)),
        )
