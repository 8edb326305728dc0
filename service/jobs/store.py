"""Durable job state in SQLite (WAL): jobs, their frames, the stored artifacts, an event log.

Every change of state is one transaction, so a crash at any point leaves a state the runner
resumes from: a job is *prepared* (its keyframes and USD on disk) only once its frame rows
exist, and a frame is done only together with the artifacts it names.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .migrations import migrate
from .models import FrameStatus, JobBase, JobKind, JobStatus

__all__ = [
    "AssetRow",
    "AssetUsage",
    "EventRow",
    "FrameRow",
    "JobRow",
    "JobStore",
    "NewJob",
    "StoredFrame",
    "Usage",
    "request_digest",
]

SCHEMA_VERSION = 5

_SCHEMA = """
CREATE TABLE IF NOT EXISTS batches (
    id TEXT PRIMARY KEY,
    idempotency_key TEXT UNIQUE,
    request TEXT NOT NULL,
    request_sha256 TEXT NOT NULL,
    created_at TEXT NOT NULL,
    owner TEXT NOT NULL DEFAULT 'anonymous'
);
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    status TEXT NOT NULL,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    scene TEXT NOT NULL,
    priority INTEGER NOT NULL,
    request TEXT NOT NULL,
    request_sha256 TEXT NOT NULL,
    idempotency_key TEXT UNIQUE,
    prepared INTEGER NOT NULL DEFAULT 0,
    frames_total INTEGER NOT NULL DEFAULT 0,
    frames_done INTEGER NOT NULL DEFAULT 0,
    activity TEXT NOT NULL DEFAULT '',
    error TEXT,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL,
    finished_at TEXT,
    batch_id TEXT REFERENCES batches(id),
    owner TEXT NOT NULL DEFAULT 'anonymous',
    frames_asked INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS jobs_queue ON jobs (status, priority DESC, created_at);
CREATE INDEX IF NOT EXISTS jobs_finished ON jobs (finished_at);
CREATE INDEX IF NOT EXISTS jobs_batch ON jobs (batch_id);
CREATE INDEX IF NOT EXISTS jobs_owner ON jobs (owner, status);
CREATE INDEX IF NOT EXISTS jobs_owner_created ON jobs (owner, created_at);
CREATE TABLE IF NOT EXISTS frames (
    job_id TEXT NOT NULL REFERENCES jobs(id),
    idx INTEGER NOT NULL,
    status TEXT NOT NULL,
    attempts INTEGER NOT NULL DEFAULT 0,
    exr TEXT,
    png TEXT,
    thumb TEXT,
    error TEXT,
    spp INTEGER,
    noise REAL,
    version TEXT,
    PRIMARY KEY (job_id, idx)
);
CREATE INDEX IF NOT EXISTS frames_exr ON frames (exr);
CREATE INDEX IF NOT EXISTS frames_png ON frames (png);
CREATE INDEX IF NOT EXISTS frames_thumb ON frames (thumb);
CREATE TABLE IF NOT EXISTS artifacts (
    digest TEXT PRIMARY KEY,
    bytes INTEGER NOT NULL
);
-- The store's size as a running total: a submission reads it, and a SUM would grow with it.
CREATE TABLE IF NOT EXISTS totals (
    id INTEGER PRIMARY KEY CHECK (id = 0),
    stored_bytes INTEGER NOT NULL
);
INSERT OR IGNORE INTO totals SELECT 0, COALESCE(SUM(bytes), 0) FROM artifacts;
CREATE TRIGGER IF NOT EXISTS artifact_stored AFTER INSERT ON artifacts
    BEGIN UPDATE totals SET stored_bytes = stored_bytes + NEW.bytes; END;
CREATE TRIGGER IF NOT EXISTS artifact_removed AFTER DELETE ON artifacts
    BEGIN UPDATE totals SET stored_bytes = stored_bytes - OLD.bytes; END;
-- Uploaded models, one row per owner: the same bytes from two owners are one package.
CREATE TABLE IF NOT EXISTS assets (
    id TEXT NOT NULL,
    owner TEXT NOT NULL,
    name TEXT NOT NULL,
    document TEXT NOT NULL,
    created_at TEXT NOT NULL,
    PRIMARY KEY (owner, id)
);
CREATE INDEX IF NOT EXISTS assets_id ON assets (id);
-- A package whose last owner deleted it, while its files are being removed: no owner may
-- claim it until they are gone.
CREATE TABLE IF NOT EXISTS assets_removing (id TEXT PRIMARY KEY);
-- Bytes the store holds beside the frames, counted in the running total with them: each
-- job's own files (its USD, previews, comparison sheet, dataset) and each asset package
-- (once, however many owners hold it).
CREATE TABLE IF NOT EXISTS job_files (job_id TEXT PRIMARY KEY, bytes INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS asset_packages (id TEXT PRIMARY KEY, bytes INTEGER NOT NULL);
CREATE TRIGGER IF NOT EXISTS job_files_added AFTER INSERT ON job_files
    BEGIN UPDATE totals SET stored_bytes = stored_bytes + NEW.bytes; END;
CREATE TRIGGER IF NOT EXISTS job_files_changed AFTER UPDATE ON job_files
    BEGIN UPDATE totals SET stored_bytes = stored_bytes + NEW.bytes - OLD.bytes; END;
CREATE TRIGGER IF NOT EXISTS job_files_removed AFTER DELETE ON job_files
    BEGIN UPDATE totals SET stored_bytes = stored_bytes - OLD.bytes; END;
CREATE TRIGGER IF NOT EXISTS asset_package_added AFTER INSERT ON asset_packages
    BEGIN UPDATE totals SET stored_bytes = stored_bytes + NEW.bytes; END;
CREATE TRIGGER IF NOT EXISTS asset_package_removed AFTER DELETE ON asset_packages
    BEGIN UPDATE totals SET stored_bytes = stored_bytes - OLD.bytes; END;
-- Packages recorded before they were counted are counted once, when this runs first.
INSERT OR IGNORE INTO asset_packages
    SELECT id, MAX(json_extract(document, '$.bytes')) FROM assets GROUP BY id;
CREATE TABLE IF NOT EXISTS events (
    job_id TEXT NOT NULL REFERENCES jobs(id),
    seq INTEGER NOT NULL,
    type TEXT NOT NULL,
    data TEXT NOT NULL,
    PRIMARY KEY (job_id, seq)
);
"""

_JOB_COLUMNS = ", ".join(["prepared", *JobBase.model_fields])


def _now() -> str:
    return datetime.now(UTC).isoformat()


def _scoped(owner: str, key: str) -> str:
    """An idempotency key as stored: each owner's keys are their own."""
    return f"{owner}\x1f{key}"


def request_digest(request: dict[str, Any]) -> str:
    """SHA-256 of a request in canonical JSON: an idempotency key's body compares by it."""
    canonical = json.dumps(request, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


class JobRow(JobBase):
    """A job as stored; ``prepared`` once its keyframes, USD and frame rows exist."""

    prepared: bool


@dataclass(frozen=True)
class FrameRow:
    index: int
    status: FrameStatus
    attempts: int
    exr: str | None
    png: str | None
    thumb: str | None
    error: str | None
    spp: int | None = None
    noise: float | None = None
    #: Which rendering its files are: ``draft`` (a progressive job's first look, while the
    #: frame is not done), ``final``, or None before either.
    version: str | None = None


@dataclass(frozen=True)
class StoredFrame:
    """A rendered frame's artifacts (digest → size in bytes, and which is which), the samples
    it took and its estimated noise."""

    index: int
    exr: str
    png: str | None
    thumb: str | None
    sizes: dict[str, int]
    spp: int | None = None
    noise: float | None = None


def _count_sizes(db: sqlite3.Connection, frame: StoredFrame) -> None:
    """Count a recorded frame's files among the stored bytes (each digest once)."""
    db.executemany(
        "INSERT OR IGNORE INTO artifacts (digest, bytes) VALUES (?, ?)", list(frame.sizes.items())
    )


@dataclass(frozen=True)
class NewJob:
    """A job to make: its request, as admitted, and its price in frames."""

    request: dict[str, Any]
    kind: JobKind
    scene: str
    priority: int
    frames: int


@dataclass(frozen=True)
class Usage:
    """An owner's jobs now, and the frames they asked for in a window."""

    queued: int
    running: int
    frames: int
    oldest: datetime | None  # the first job in the window, for when it frees up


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


def _asset_row(row: sqlite3.Row) -> AssetRow:
    return AssetRow(
        row["id"],
        row["owner"],
        row["name"],
        json.loads(row["document"]),
        datetime.fromisoformat(row["created_at"]),
    )


@dataclass(frozen=True)
class EventRow:
    seq: int
    type: str
    data: dict[str, Any]


class JobStore:
    """All job state, in one SQLite file; safe to share between threads."""

    def __init__(self, path: Path, size_of: Callable[[str], int]) -> None:
        """Open (or make) the job state at ``path``, upgrading one an earlier version wrote.

        ``size_of`` gives a stored artifact's size, for an upgrade from a version that did not
        record it: required, so that no upgrade can count the store as empty by forgetting it.
        """
        path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._lock = threading.RLock()
        self._marks: dict[str, int] = {}
        with self._lock:
            version = self._db.execute("PRAGMA user_version").fetchone()[0]
            made = self._db.execute(
                "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'jobs'"
            ).fetchone()
            if made:
                version = migrate(self._db, version, request_digest, size_of)
            if made and version != SCHEMA_VERSION:
                raise RuntimeError(
                    f"{path} holds job state of schema {version}, newer than this version's "
                    f"{SCHEMA_VERSION}: upgrade arcball-render, or serve from a new --data-dir"
                )
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA foreign_keys=ON")
            self._db.executescript(_SCHEMA)
            self._db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def close(self) -> None:
        """Checkpoint the write-ahead log and close the file."""
        with self._lock:
            self._db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            self._db.close()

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

    def _select(self, where: str, args: Sequence[Any], tail: str = "") -> list[JobRow]:
        with self._lock:
            rows = self._db.execute(
                f"SELECT {_JOB_COLUMNS} FROM jobs {where} {tail}", list(args)
            ).fetchall()
        return [JobRow.model_validate(dict(row)) for row in rows]

    # Jobs: made, found, listed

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
        key = None if idempotency_key is None else _scoped(owner, idempotency_key)
        with self._transaction() as db:
            if key is not None:
                row = db.execute("SELECT id FROM jobs WHERE idempotency_key = ?", (key,)).fetchone()
                if row is not None:
                    return self._get(row["id"]), False
            job = NewJob(request, kind, scene, priority, frames)
            job_id = self._insert_job(db, job, key, None, owner)
        return self._get(job_id), True

    def _insert_job(
        self,
        db: sqlite3.Connection,
        job: NewJob,
        idempotency_key: str | None,
        batch_id: str | None,
        owner: str,
    ) -> str:
        job_id = uuid.uuid4().hex
        now = _now()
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
                (_scoped(owner, key),),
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
        key = None if idempotency_key is None else _scoped(owner, idempotency_key)
        with self._transaction() as db:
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
                (batch_id, key, json.dumps(request), request_digest(request), _now(), owner),
            )
            for job in jobs:
                self._insert_job(db, job, None, batch_id, owner)
        return batch_id, True

    def batch_by_idempotency_key(self, key: str, owner: str) -> tuple[str, str] | None:
        """The batch ``owner`` made with this key and its request's digest, or None."""
        with self._lock:
            row = self._db.execute(
                "SELECT id, request_sha256 FROM batches WHERE idempotency_key = ?",
                (_scoped(owner, key),),
            ).fetchone()
        return None if row is None else (row["id"], row["request_sha256"])

    def batch(self, batch_id: str, owner: str | None = None) -> list[JobRow] | None:
        """A batch's jobs in the order they were made; None if unknown, or not ``owner``'s
        (None: anyone's). Both are one indexed lookup, so neither answers sooner."""
        with self._lock:
            row = self._db.execute(
                "SELECT 1 FROM batches WHERE id = ?1 AND (?2 IS NULL OR owner = ?2)",
                (batch_id, owner),
            ).fetchone()
            if row is None:
                return None
            return self._select("WHERE batch_id = ?", [batch_id], "ORDER BY rowid")

    def get(self, job_id: str) -> JobRow | None:
        """One job, or None."""
        rows = self._select("WHERE id = ?", [job_id])
        return rows[0] if rows else None

    def _get(self, job_id: str) -> JobRow:
        job = self.get(job_id)
        assert job is not None
        return job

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
                "SELECT SUM(status = 'queued') AS queued, SUM(status = 'running') AS running,"
                " SUM(CASE WHEN created_at >= ?2 THEN frames_asked ELSE 0 END) AS frames,"
                " MIN(CASE WHEN created_at >= ?2 THEN created_at END) AS oldest"
                " FROM jobs WHERE owner = ?1",
                (owner, since.isoformat()),
            ).fetchone()
        oldest = None if row["oldest"] is None else datetime.fromisoformat(row["oldest"])
        return Usage(row["queued"] or 0, row["running"] or 0, row["frames"] or 0, oldest)

    # A job's life

    def next_queued(self, running_per_owner: int | None = None) -> JobRow | None:
        """Take the queued job of highest priority (oldest first) and mark it running; with
        ``running_per_owner``, only of an owner who has fewer jobs running."""
        quota = (
            ""
            if running_per_owner is None
            else " AND (SELECT COUNT(*) FROM jobs r WHERE r.owner = jobs.owner"
            f" AND r.status = 'running') < {int(running_per_owner)}"
        )
        with self._transaction() as db:
            row = db.execute(
                f"SELECT id FROM jobs WHERE status = 'queued'{quota}"
                " ORDER BY priority DESC, created_at LIMIT 1"
            ).fetchone()
            if row is None:
                return None
            db.execute(
                "UPDATE jobs SET status = 'running', activity = 'starting', updated_at = ? WHERE id = ?",
                (_now(), row["id"]),
            )
            self._event(db, row["id"], "status", {"status": "running"})
        return self._get(row["id"])

    def requeue_running(self) -> int:
        """After a restart: jobs that were running go back to the queue. Returns how many."""
        with self._transaction() as db:
            ids = [r["id"] for r in db.execute("SELECT id FROM jobs WHERE status = 'running'")]
            for job_id in ids:
                self._back_to_queue(db, job_id, "requeued after a restart", "restart")
        return len(ids)

    def interrupt(self, job_id: str) -> None:
        """The service is stopping: the job goes back to the queue, its rendered frames kept."""
        with self._transaction() as db:
            self._back_to_queue(db, job_id, "requeued: the service stopped", "stop")

    def _back_to_queue(
        self, db: sqlite3.Connection, job_id: str, activity: str, reason: str
    ) -> None:
        db.execute(
            "UPDATE jobs SET status = 'queued', activity = ?, updated_at = ? WHERE id = ?",
            (activity, _now(), job_id),
        )
        self._release(db, job_id)
        self._event(db, job_id, "status", {"status": "queued", "reason": reason})

    @staticmethod
    def _release(db: sqlite3.Connection, job_id: str) -> None:
        db.execute(
            "UPDATE frames SET status = 'pending' WHERE job_id = ? AND status = 'running'",
            (job_id,),
        )

    def prepare(self, job_id: str, count: int) -> None:
        """Record that a job's keyframes and USD are written and it has ``count`` frames."""
        with self._transaction() as db:
            db.executemany(
                "INSERT OR IGNORE INTO frames (job_id, idx, status) VALUES (?, ?, 'pending')",
                [(job_id, i) for i in range(count)],
            )
            db.execute(
                "UPDATE jobs SET prepared = 1, frames_total = ?, updated_at = ? WHERE id = ?",
                (count, _now(), job_id),
            )

    def frames(self, job_id: str, start: int = 0, stop: int | None = None) -> list[FrameRow]:
        """Frames ``start ≤ index < stop`` of a job (all by default), in order."""
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM frames WHERE job_id = ? AND idx >= ? AND idx < ? ORDER BY idx",
                (job_id, start, 2**62 if stop is None else stop),
            ).fetchall()
        return [
            FrameRow(
                r["idx"],
                FrameStatus(r["status"]),
                r["attempts"],
                r["exr"],
                r["png"],
                r["thumb"],
                r["error"],
                r["spp"],
                r["noise"],
                r["version"],
            )
            for r in rows
        ]

    def frame(self, job_id: str, index: int) -> FrameRow | None:
        """One frame of a job, or None."""
        found = self.frames(job_id, index, index + 1)
        return found[0] if found else None

    def frames_started(self, job_id: str, indices: Sequence[int]) -> None:
        """A worker began rendering these frames: one more attempt each."""
        with self._transaction() as db:
            running = db.execute("SELECT status FROM jobs WHERE id = ?", (job_id,)).fetchone()
            # A start reported after its chunk's result, or after a cancel, changes no status.
            status = "CASE WHEN status = 'pending' THEN 'running' ELSE status END"
            if running is None or running["status"] != "running":
                status = "status"
            db.executemany(
                f"UPDATE frames SET attempts = attempts + 1, status = {status}"
                " WHERE job_id = ? AND idx = ?",
                [(job_id, i) for i in indices],
            )

    def frame_done(self, job_id: str, frame: StoredFrame) -> list[str]:
        """A frame is rendered and its artifacts are in the store.

        Returns the digests of the draft it replaces that no frame names any more (their
        files may go).
        """
        with self._transaction() as db:
            _count_sizes(db, frame)
            draft = db.execute(
                "SELECT exr, png, thumb FROM frames WHERE job_id = ? AND idx = ?"
                " AND version = 'draft' AND status != 'done'",
                (job_id, frame.index),
            ).fetchone()
            changed = db.execute(
                "UPDATE frames SET status = 'done', exr = ?, png = ?, thumb = ?, spp = ?,"
                " noise = ?, version = 'final', error = NULL"
                " WHERE job_id = ? AND idx = ? AND status != 'done'",
                (frame.exr, frame.png, frame.thumb, frame.spp, frame.noise, job_id, frame.index),
            ).rowcount
            row = db.execute(
                "UPDATE jobs SET frames_done = frames_done + ?, updated_at = ? WHERE id = ?"
                " RETURNING frames_done, frames_total",
                (changed, _now(), job_id),
            ).fetchone()
            done, total = row["frames_done"], row["frames_total"]
            db.execute(
                "UPDATE jobs SET activity = ? WHERE id = ?",
                (f"rendered {done}/{total} frames", job_id),
            )
            self._event(
                db,
                job_id,
                "progress",
                {"frame": frame.index, "frames_done": done, "frames_total": total},
            )
            replaced = {d for d in (draft or ()) if d} - set(frame.sizes)
            orphans = self.unreferenced(replaced)
            db.executemany("DELETE FROM artifacts WHERE digest = ?", [(d,) for d in orphans])
        return orphans

    def frame_draft(self, job_id: str, frame: StoredFrame) -> None:
        """A progressive job's draft of a frame is in the store: its files are the frame's
        until the final one comes (a frame already done keeps its own)."""
        with self._transaction() as db:
            changed = db.execute(
                "UPDATE frames SET exr = ?, png = ?, thumb = ?, spp = ?, noise = ?,"
                " version = 'draft' WHERE job_id = ? AND idx = ? AND version IS NULL",
                (frame.exr, frame.png, frame.thumb, frame.spp, frame.noise, job_id, frame.index),
            ).rowcount
            if not changed:  # its final came first: the runner removes the draft's files
                return
            _count_sizes(db, frame)
            (drafts,) = db.execute(
                "SELECT COUNT(*) FROM frames WHERE job_id = ? AND version IS NOT NULL", (job_id,)
            ).fetchone()
            (total,) = db.execute(
                "SELECT frames_total FROM jobs WHERE id = ?", (job_id,)
            ).fetchone()
            self._event(
                db,
                job_id,
                "draft",
                {"frame": frame.index, "drafts_done": drafts, "frames_total": total},
            )

    def frame_failed(self, job_id: str, indices: list[int], error: str) -> None:
        """These frames failed after every retry."""
        with self._transaction() as db:
            db.executemany(
                "UPDATE frames SET status = 'failed', error = ? WHERE job_id = ? AND idx = ?",
                [(error, job_id, i) for i in indices],
            )
            self._event(db, job_id, "frame-error", {"frames": indices, "error": error})

    def set_activity(self, job_id: str, activity: str) -> None:
        """What a running job is doing now, in words."""
        with self._transaction() as db:
            db.execute(
                "UPDATE jobs SET activity = ?, updated_at = ? WHERE id = ?",
                (activity, _now(), job_id),
            )
            self._event(db, job_id, "activity", {"activity": activity})

    def finish(self, job_id: str, status: JobStatus, error: str | None = None) -> None:
        """A job has ended; frames no worker will finish go back to pending."""
        now = _now()
        with self._transaction() as db:
            db.execute(
                "UPDATE jobs SET status = ?, error = ?, activity = ?, updated_at = ?,"
                " finished_at = ? WHERE id = ?",
                (status.value, error, status.value, now, now, job_id),
            )
            self._release(db, job_id)
            self._event(
                db,
                job_id,
                "status",
                {"status": status.value, **({"error": error} if error else {})},
            )

    def request_cancel(self, job_id: str) -> JobRow | None:
        """Cancel a queued job at once; ask a running one to stop. None if it has finished."""
        now = _now()
        with self._transaction() as db:
            row = db.execute("SELECT status FROM jobs WHERE id = ?", (job_id,)).fetchone()
            if row is None or JobStatus(row["status"]).finished:
                return None
            if row["status"] == "queued":
                db.execute(
                    "UPDATE jobs SET status = 'canceled', activity = 'canceled', updated_at = ?,"
                    " finished_at = ? WHERE id = ?",
                    (now, now, job_id),
                )
                self._event(db, job_id, "status", {"status": "canceled"})
            else:
                db.execute(
                    "UPDATE jobs SET cancel_requested = 1, activity = 'cancel requested', updated_at = ? WHERE id = ?",
                    (now, job_id),
                )
                self._event(db, job_id, "activity", {"activity": "cancel requested"})
        return self.get(job_id)

    def set_priority(self, job_id: str, priority: int) -> JobRow | None:
        """Change the priority of a job that has not finished (a running job's frames not yet
        started take it); None if it has finished."""
        with self._transaction() as db:
            changed = db.execute(
                "UPDATE jobs SET priority = ?, updated_at = ?"
                " WHERE id = ? AND status IN ('queued', 'running')",
                (priority, _now(), job_id),
            ).rowcount
        return self.get(job_id) if changed else None

    def requeue(self, job_id: str) -> JobRow | None:
        """Queue a failed or canceled job again; its rendered frames are kept.

        The status is checked and changed in one statement: of simultaneous retries one
        wins, and a job that is queued, running or gone is left alone (None).
        """
        with self._transaction() as db:
            changed = db.execute(
                "UPDATE jobs SET status = 'queued', cancel_requested = 0, error = NULL,"
                " activity = 'retrying', updated_at = ?, finished_at = NULL"
                " WHERE id = ? AND status IN ('failed', 'canceled')",
                (_now(), job_id),
            ).rowcount
            if not changed:
                return None
            db.execute(
                "UPDATE frames SET status = 'pending' WHERE job_id = ? AND status != 'done'",
                (job_id,),
            )
            self._event(db, job_id, "status", {"status": "queued", "reason": "retry"})
        return self._get(job_id)

    # Events

    def log_event(self, job_id: str, kind: str, data: dict[str, Any]) -> None:
        """Add an event to a job's log (and its event stream)."""
        with self._transaction() as db:
            self._event(db, job_id, kind, data)

    def events_after(self, job_id: str, seq: int, limit: int = 1000) -> list[EventRow]:
        """Up to ``limit`` of a job's events after ``seq``, in order."""
        with self._lock:
            rows = self._db.execute(
                "SELECT seq, type, data FROM events WHERE job_id = ? AND seq > ? ORDER BY seq LIMIT ?",
                (job_id, seq, limit),
            ).fetchall()
        return [EventRow(r["seq"], r["type"], json.loads(r["data"])) for r in rows]

    def event_mark(self, job_id: str) -> int:
        """A number that changes whenever this process adds an event to ``job_id``'s log:
        an event stream reads the log only when it has changed."""
        return self._marks.get(job_id, 0)

    def _event(self, db: sqlite3.Connection, job_id: str, kind: str, data: dict[str, Any]) -> None:
        self._marks[job_id] = self._marks.get(job_id, 0) + 1
        seq = db.execute(
            "SELECT COALESCE(MAX(seq), 0) + 1 FROM events WHERE job_id = ?", (job_id,)
        ).fetchone()[0]
        db.execute(
            "INSERT INTO events (job_id, seq, type, data) VALUES (?, ?, ?, ?)",
            (job_id, seq, kind, json.dumps(data)),
        )

    # Artifacts and retention

    def referenced_digests(self) -> set[str]:
        """Every artifact digest a frame of any job names."""
        with self._lock:
            rows = self._db.execute("SELECT exr, png, thumb FROM frames").fetchall()
        return {d for row in rows for d in row if d}

    def unreferenced(self, digests: set[str]) -> list[str]:
        """Those of ``digests`` that no frame of any job names, sorted."""
        with self._lock:
            return [
                d
                for d in sorted(digests)
                if self._db.execute(
                    "SELECT 1 FROM frames WHERE exr = ?1 OR png = ?1 OR thumb = ?1 LIMIT 1", (d,)
                ).fetchone()
                is None
            ]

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
                "INSERT INTO job_files (job_id, bytes) VALUES (?1, ?2)"
                " ON CONFLICT (job_id) DO UPDATE SET bytes = ?2",
                (job_id, total),
            )

    def owner_bytes(self, owner: str) -> tuple[int, int, int]:
        """``(assets, their bytes, bytes of their jobs' own files)`` of ``owner``."""
        with self._lock:
            assets = self._owner_assets(self._db, owner)
            files = self._db.execute(
                "SELECT COALESCE(SUM(f.bytes), 0) FROM job_files f JOIN jobs j ON j.id = f.job_id"
                " WHERE j.owner = ?",
                (owner,),
            ).fetchone()
        return (*assets, int(files[0]))

    @staticmethod
    def _owner_assets(db: sqlite3.Connection, owner: str) -> tuple[int, int]:
        """How many assets ``owner`` holds, and their packages' bytes."""
        row = db.execute(
            "SELECT COUNT(*), COALESCE(SUM(json_extract(document, '$.bytes')), 0)"
            " FROM assets WHERE owner = ?",
            (owner,),
        ).fetchone()
        return int(row[0]), int(row[1])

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
        with self._transaction() as db:
            row = db.execute("SELECT status FROM jobs WHERE id = ?", (job_id,)).fetchone()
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
            orphans = self.unreferenced(digests)
            db.executemany("DELETE FROM artifacts WHERE digest = ?", [(d,) for d in orphans])
        return orphans

    # Assets

    def add_asset(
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
        with self._transaction() as db:
            if db.execute("SELECT 1 FROM assets_removing WHERE id = ?", (asset_id,)).fetchone():
                return None
            mine = db.execute(
                "SELECT 1 FROM assets WHERE id = ? AND owner = ?", (asset_id, owner)
            ).fetchone()
            if mine is None:
                count, held = self._owner_assets(db, owner)
                total = db.execute("SELECT stored_bytes FROM totals").fetchone()[0]
                stored = db.execute(
                    "SELECT 1 FROM asset_packages WHERE id = ?", (asset_id,)
                ).fetchone()
                check(AssetUsage(count, held, int(total), stored is not None))
            db.execute(
                "INSERT OR IGNORE INTO asset_packages (id, bytes) VALUES (?, ?)",
                (asset_id, int(document.get("bytes", 0))),
            )
            db.execute(
                "INSERT OR IGNORE INTO assets (id, owner, name, document, created_at)"
                " VALUES (?, ?, ?, ?, ?)",
                (asset_id, owner, name, json.dumps(document), _now()),
            )
        found = self.asset(asset_id, owner)
        assert found is not None
        return found

    def asset(self, asset_id: str, owner: str | None) -> AssetRow | None:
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

    def assets(self, owner: str | None, limit: int, offset: int) -> tuple[list[AssetRow], int]:
        """An owner's assets (``None``: everyone's), newest first, and how many there are."""
        where, args = ("", []) if owner is None else ("WHERE owner = ?", [owner])
        with self._lock:
            rows = self._db.execute(
                f"SELECT * FROM assets {where} ORDER BY created_at DESC, id LIMIT ? OFFSET ?",
                [*args, limit, offset],
            ).fetchall()
            total = self._db.execute(f"SELECT COUNT(*) FROM assets {where}", args).fetchone()[0]
        return [_asset_row(r) for r in rows], int(total)

    def delete_asset(self, asset_id: str, owner: str) -> tuple[int, bool]:
        """Forget an owner's asset unless a queued or running job of theirs uses it.

        Returns
        -------
        users : int
            Unfinished jobs that use it (nothing was deleted when this is not 0).
        last : bool
            Whether no owner holds the package any more, so its files may go: it is marked
            as being removed until :meth:`asset_removed`, and no one may claim it meanwhile.
        """
        unfinished = [s.value for s in JobStatus if not s.finished]
        with self._transaction() as db:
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
                db.execute("INSERT OR IGNORE INTO assets_removing (id) VALUES (?)", (asset_id,))
                db.execute("DELETE FROM asset_packages WHERE id = ?", (asset_id,))
        return 0, left[0] == 0

    def asset_removed(self, asset_id: str) -> None:
        """The package's files are gone: it may be uploaded again."""
        with self._transaction() as db:
            db.execute("DELETE FROM assets_removing WHERE id = ?", (asset_id,))
