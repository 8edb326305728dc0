"""A job"s life: taken from the queue, prepared, its frames rendered, finished, canceled, retried."""

from __future__ import annotations

from collections.abc import Sequence

from ...database import Connection
from ..models import FrameStatus, JobStatus
from .artifacts import ARTIFACTS, count_sizes, unreferenced
from .events import EventLog
from .rows import FrameRow, JobRow, StoredFrame, utc_now

__all__ = ["JobLifecycle"]


class JobLifecycle(EventLog):
    """Every change of a job's status, and of its frames'."""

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
                f" ORDER BY priority DESC, created_at LIMIT 1{self._database.skip_locked}"
            ).fetchone()
            if row is None:
                return None
            db.execute(
                "UPDATE jobs SET status = 'running', activity = 'starting', updated_at = ? WHERE id = ?",
                (utc_now(), row["id"]),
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

    def _back_to_queue(self, db: Connection, job_id: str, activity: str, reason: str) -> None:
        db.execute(
            "UPDATE jobs SET status = 'queued', activity = ?, updated_at = ? WHERE id = ?",
            (activity, utc_now(), job_id),
        )
        self._release(db, job_id)
        self._event(db, job_id, "status", {"status": "queued", "reason": reason})

    @staticmethod
    def _release(db: Connection, job_id: str) -> None:
        db.execute(
            "UPDATE frames SET status = 'pending' WHERE job_id = ? AND status = 'running'",
            (job_id,),
        )

    def prepare(self, job_id: str, count: int) -> None:
        """Record that a job's keyframes and USD are written and it has ``count`` frames."""
        with self._transaction() as db:
            db.executemany(
                "INSERT INTO frames (job_id, idx, status) VALUES (?, ?, 'pending')"
                " ON CONFLICT DO NOTHING",
                [(job_id, i) for i in range(count)],
            )
            db.execute(
                "UPDATE jobs SET prepared = 1, frames_total = ?, updated_at = ? WHERE id = ?",
                (count, utc_now(), job_id),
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
            running = db.execute(
                f"SELECT status FROM jobs WHERE id = ?{self._database.for_update}", (job_id,)
            ).fetchone()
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

        Returns the digests that no frame names any more (their files may go): the draft's it
        replaces, or this result's own when the frame was done already.
        """
        with self._transaction(ARTIFACTS) as db:
            count_sizes(db, frame)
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
                (changed, utc_now(), job_id),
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
            if not changed:  # a retried chunk's second result: what it alone names goes
                replaced |= set(frame.sizes)
            orphans = unreferenced(db, replaced)
            db.executemany("DELETE FROM artifacts WHERE digest = ?", [(d,) for d in orphans])
        return orphans

    def frame_draft(self, job_id: str, frame: StoredFrame) -> None:
        """A progressive job's draft of a frame is in the store: its files are the frame's
        until the final one comes (a frame already done keeps its own)."""
        with self._transaction(ARTIFACTS) as db:
            changed = db.execute(
                "UPDATE frames SET exr = ?, png = ?, thumb = ?, spp = ?, noise = ?,"
                " version = 'draft' WHERE job_id = ? AND idx = ? AND version IS NULL",
                (frame.exr, frame.png, frame.thumb, frame.spp, frame.noise, job_id, frame.index),
            ).rowcount
            if not changed:  # its final came first: the runner removes the draft's files
                return
            count_sizes(db, frame)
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
                (activity, utc_now(), job_id),
            )
            self._event(db, job_id, "activity", {"activity": activity})

    def finish(self, job_id: str, status: JobStatus, error: str | None = None) -> None:
        """A job has ended; frames no worker will finish go back to pending."""
        now = utc_now()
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
        now = utc_now()
        with self._transaction() as db:
            row = db.execute(
                f"SELECT status FROM jobs WHERE id = ?{self._database.for_update}", (job_id,)
            ).fetchone()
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
                (priority, utc_now(), job_id),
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
                (utc_now(), job_id),
            ).rowcount
            if not changed:
                return None
            db.execute(
                "UPDATE frames SET status = 'pending' WHERE job_id = ? AND status != 'done'",
                (job_id,),
            )
            self._event(db, job_id, "status", {"status": "queued", "reason": "retry"})
            # Read before the commit: a runner may start the job as soon as it is queued,
            # and the retry answers with the state it made (a test saw "running").
            return self._row(db, job_id)
