"""Each job"s event log: what its stream and ``/log`` replay, in order."""

from __future__ import annotations

import json
from typing import Any

from ...database import Connection, Database
from .database import JobTables
from .rows import EventRow

__all__ = ["EventLog"]


class EventLog(JobTables):
    """Events written in the transaction of the change they tell of."""

    def __init__(self, database: Database) -> None:
        super().__init__(database)
        self._marks: dict[str, int] = {}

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

    def _event(self, db: Connection, job_id: str, kind: str, data: dict[str, Any]) -> None:
        self._marks[job_id] = self._marks.get(job_id, 0) + 1
        seq = db.execute(
            "UPDATE jobs SET event_seq = event_seq + 1 WHERE id = ? RETURNING event_seq",
            (job_id,),
        ).fetchone()[0]
        db.execute(
            "INSERT INTO events (job_id, seq, type, data) VALUES (?, ?, ?, ?)",
            (job_id, seq, kind, json.dumps(data)),
        )
