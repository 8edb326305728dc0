"""The job store opens state an earlier version wrote, upgraded in place."""

from __future__ import annotations

import json
import sqlite3
from datetime import UTC, datetime
from pathlib import Path

from service.jobs.models import FrameStatus, JobKind, JobStatus
from service.jobs.store import SCHEMA_VERSION, JobStore, StoredFrame, request_digest

#: The schema of arcball-render's first HTTP service (schema 0), as it wrote it.
SCHEMA_0 = (Path(__file__).parent / "data" / "jobs-schema-0.sql").read_text()


def _no_files(digest: str) -> int:
    """What a new store asks of artifacts it never held: nothing is there to size."""
    raise AssertionError(f"a new store asked the size of {digest}")


def test_state_of_schema_0_is_upgraded_in_place(tmp_path: Path) -> None:
    path = tmp_path / "jobs.sqlite3"
    old = sqlite3.connect(path)
    old.executescript(SCHEMA_0)
    request = {"turntable": {"frames": 3}, "scene": "die"}
    now = "2026-12-13T10:00:00+00:00"
    for job_id, status in (("done", "succeeded"), ("waiting", "queued")):
        old.execute(
            "INSERT INTO jobs (id, kind, status, scene, priority, request, frames_total,"
            " activity, created_at, updated_at) VALUES (?, 'turntable', ?, 'die', 50, ?, 3, '', ?, ?)",
            (job_id, status, json.dumps(request), now, now),
        )
    old.executemany(
        "INSERT INTO frames (job_id, idx, status, attempts, exr, png) VALUES ('done', ?, ?, 1, ?, ?)",
        [
            (0, "done", "a" * 64, "b" * 64),
            (1, "done", "c" * 64, "b" * 64),
            (2, "pending", None, None),
        ],
    )
    old.execute("UPDATE jobs SET idempotency_key = 'k1' WHERE id = 'waiting'")
    old.commit()
    old.close()

    store = JobStore(path, size_of=lambda digest: {"a": 10, "b": 20, "c": 30}[digest[0]])
    done, waiting = store.get("done"), store.get("waiting")
    assert done is not None and waiting is not None
    assert done.status is JobStatus.succeeded and done.prepared and done.frames_done == 2
    assert waiting.frames_done == 0 and waiting.frames_total == 3
    assert store.by_idempotency_key("none", "anonymous") is None
    assert done.owner == waiting.owner == "anonymous"  # made before accounts, with auth off
    found = store.by_idempotency_key("k1", "anonymous")
    assert found is not None and found[0].id == "waiting"
    assert store.by_idempotency_key("k1", "alice") is None  # keys are their owner's
    assert store.usage("anonymous", datetime(2026, 12, 13, tzinfo=UTC)).frames == 6
    assert store.stored_bytes() == 60  # a, b (shared by two frames) and c, once each
    assert store.referenced_digests() == {"a" * 64, "b" * 64, "c" * 64}
    assert [f.status for f in store.frames("done")] == [
        FrameStatus.done,
        FrameStatus.done,
        FrameStatus.pending,
    ]
    assert store.finished_before(None) == ["done"]
    database = sqlite3.connect(path)
    assert database.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    digest = database.execute("SELECT request_sha256 FROM jobs WHERE id = 'done'").fetchone()[0]
    assert digest == request_digest(request)
    database.close()
    store.close()
    again = JobStore(path, size_of=_no_files)  # opened again: nothing left to upgrade
    assert again.get("done") is not None and again.stored_bytes() == 60
    assert again.delete("done") == ["a" * 64, "b" * 64, "c" * 64] and again.stored_bytes() == 0


def test_a_new_store_starts_at_the_current_schema(tmp_path: Path) -> None:
    store = JobStore(tmp_path / "jobs.sqlite3", size_of=_no_files)
    store.close()
    database = sqlite3.connect(tmp_path / "jobs.sqlite3")
    assert database.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION


def test_the_stored_size_counts_each_artifact_once(tmp_path: Path) -> None:
    store = JobStore(tmp_path / "jobs.sqlite3", size_of=_no_files)
    job, _ = store.create({"turntable": {}}, JobKind.turntable, "die", 50, None, "alice", 2)
    store.prepare(job.id, 2)
    store.frame_done(
        job.id, StoredFrame(0, "e" * 64, "p" * 64, "p" * 64, {"e" * 64: 7, "p" * 64: 5})
    )
    store.frame_done(
        job.id, StoredFrame(1, "f" * 64, "p" * 64, "p" * 64, {"f" * 64: 3, "p" * 64: 5})
    )
    assert store.stored_bytes() == 15 and store.get(job.id).frames_done == 2  # type: ignore[union-attr]
    store.finish(job.id, JobStatus.succeeded)
    assert sorted(store.delete(job.id) or []) == ["e" * 64, "f" * 64, "p" * 64]
    assert store.stored_bytes() == 0
