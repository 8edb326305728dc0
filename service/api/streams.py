"""A job's events as Server-Sent Events, with the streams held to a count and to their token.

An open stream costs a socket and a task, never a core: it reads the job's log only when
the store says the log has changed (:meth:`~service.jobs.store.JobStore.event_mark`), and
at least every few seconds otherwise (twice a second when other nodes share the database:
their writes leave no mark here). Streams are counted per owner and in all, and each
one asks every few seconds whether the token that opened it still stands: a revoked token's
streams end with a ``revoked`` event.
"""

from __future__ import annotations

import asyncio
import json
import threading
import time
from collections.abc import AsyncIterator, Callable
from typing import Any

from ..jobs.store import EventRow
from .problems import Problem
from .state import AppState

__all__ = ["EventStreams", "event_stream"]

_IDLE_S = 0.25
# How often a stream reads the log even though this process wrote nothing to it, and asks
# whether its token still stands.
_RECHECK_S = 5.0
# How often it reads a log that other nodes write to (a database they share).
_SHARED_POLL_S = 0.5


class EventStreams:
    """How many event streams are open, per owner and in all; a new one past either is refused."""

    def __init__(self, total: int, per_owner: int) -> None:
        self.total = total
        self.per_owner = per_owner
        self._open: dict[str, int] = {}
        self._lock = threading.Lock()

    def take(self, owner: str) -> None:
        """Count a new stream of ``owner``'s.

        Raises
        ------
        Problem
            429 past ``per_owner``, 503 past ``total``.
        """
        with self._lock:
            if self._open.get(owner, 0) >= self.per_owner:
                raise Problem(
                    429,
                    f"{owner} has {self.per_owner} event streams open, the limit "
                    "(max_event_streams_per_owner); close one",
                    headers={"Retry-After": "5"},
                )
            if sum(self._open.values()) >= self.total:
                raise Problem(
                    503,
                    f"{self.total} event streams are open, the limit (max_event_streams)",
                    headers={"Retry-After": "5"},
                )
            self._open[owner] = self._open.get(owner, 0) + 1

    def give(self, owner: str) -> None:
        with self._lock:
            self._open[owner] -= 1
            if not self._open[owner]:
                del self._open[owner]


def _next_events(state: AppState, job_id: str, seq: int) -> tuple[list[EventRow], bool]:
    """Events after ``seq``, and whether the stream is over (the job ended, all sent)."""
    events = state.store.events_after(job_id, seq)
    if events:
        return events, False
    job = state.store.get(job_id)
    return [], job is None or job.status.finished


def _sse(seq: int, kind: str, data: dict[str, Any]) -> str:
    return f"id: {seq}\nevent: {kind}\ndata: {json.dumps(data)}\n\n"


async def event_stream(
    state: AppState,
    job_id: str,
    after: int,
    owner: str,
    still_allowed: Callable[[], bool],
) -> AsyncIterator[str]:
    """The stream of ``job_id``'s events after ``after``, counted as one of ``owner``'s.

    ``still_allowed`` (run on a thread every few seconds) says whether the caller's token
    still stands. The stream must have been counted with :meth:`EventStreams.take`; it is
    given back when the stream ends, however it ends.
    """
    seq, mark, checked = after, -1, time.monotonic()
    poll = _SHARED_POLL_S if state.store.database.shared else _RECHECK_S
    read = checked
    try:
        while True:
            now = time.monotonic()
            recheck = now - checked >= _RECHECK_S
            if recheck:
                checked = now
                if not await asyncio.to_thread(still_allowed):
                    yield _sse(seq, "revoked", {"reason": "the token was revoked"})
                    return
            current = state.store.event_mark(job_id)
            if current != mark or recheck or now - read >= poll:
                mark, read = current, now
                # The store blocks: read it on a worker thread, never on the event loop.
                events, over = await asyncio.to_thread(_next_events, state, job_id, seq)
                for event in events:
                    seq = event.seq
                    yield _sse(event.seq, event.type, event.data)
                if over:
                    return
                if events:
                    mark = -1  # a full page may have more behind it
                    continue
            if state.stopping:
                yield _sse(
                    seq,
                    "shutdown",
                    {"reason": "the service is stopping; reconnect with Last-Event-ID"},
                )
                return
            await asyncio.sleep(_IDLE_S)
    finally:
        state.streams.give(owner)
