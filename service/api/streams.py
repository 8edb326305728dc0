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
import functools
import json
import threading
import time
from collections.abc import AsyncIterator, Callable
from datetime import UTC, datetime, timedelta
from typing import Any

from fastapi import Request

from ..jobs.store import EventRow, JobRow
from .problems import Problem
from .state import AppState, bearer_token

__all__ = ["EventStreams", "event_stream", "job_summary", "jobs_stream", "token_check"]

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


def token_check(state: AppState, request: Request) -> Callable[[], bool]:
    """Whether the token that opened a stream on ``request`` still stands (always, without
    auth)."""
    token = bearer_token(request)

    def still_allowed() -> bool:
        return not state.settings.auth or (
            token is not None and state.tokens.principal(token) is not None
        )

    return still_allowed


def _next_events(state: AppState, job_id: str, seq: int) -> tuple[list[EventRow], bool]:
    """Events after ``seq``, and whether the stream is over (the job ended, all sent)."""
    events = state.store.events_after(job_id, seq)
    if events:
        return events, False
    job = state.store.get(job_id)
    return [], job is None or job.status.finished


def _sse(seq: int | None, kind: str, data: dict[str, Any]) -> str:
    head = "" if seq is None else f"id: {seq}\n"
    return f"{head}event: {kind}\ndata: {json.dumps(data)}\n\n"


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
    seq = after

    def read() -> tuple[list[str], bool]:
        nonlocal seq
        events, over = _next_events(state, job_id, seq)
        if events:
            seq = events[-1].seq
        return [_sse(e.seq, e.type, e.data) for e in events], over

    poll = _SHARED_POLL_S if state.store.database.shared else _RECHECK_S
    mark = functools.partial(state.store.event_mark, job_id)
    async for message in _stream(state, owner, still_allowed, read, mark, poll, lambda: seq):
        yield message


#: How far back a stream of many jobs reads again each time: the changes a clock step, or
#: another node's write committed late, would otherwise hide.
_OVERLAP = timedelta(seconds=5)


def job_summary(job: JobRow) -> dict[str, Any]:
    """What a list of jobs shows of one, as a ``job`` event carries it."""
    keys = ("id", "status", "frames_done", "frames_total", "priority", "activity", "error")
    return {**{k: getattr(job, k) for k in keys}, "updated_at": job.updated_at.isoformat()}


async def jobs_stream(
    state: AppState,
    owner: str,
    everyone: bool,
    still_allowed: Callable[[], bool],
    seconds: float,
) -> AsyncIterator[str]:
    """One ``job`` event each time one of ``owner``'s jobs (``everyone``'s, for an admin)
    changes, from a little before the stream opens, for ``seconds``: what a page listing
    many jobs follows, on one connection. Counted and ended as :func:`event_stream`'s
    streams are."""
    sent: dict[str, str] = {}  # id → the updated_at last sent, within the overlap
    since = datetime.now(UTC) - _OVERLAP
    ends = time.monotonic() + seconds
    yield "retry: 1000\n\n"  # reconnect within a second of the end: well inside the overlap

    def read() -> tuple[list[str], bool]:
        nonlocal since
        now = datetime.now(UTC)
        changed = state.store.changed_since(None if everyone else owner, since.isoformat())
        messages = []
        for job in changed:
            summary = job_summary(job)
            if sent.get(job.id) != summary["updated_at"]:
                sent[job.id] = summary["updated_at"]
                messages.append(_sse(None, "job", summary))
        if len(changed) < 200:  # all read: later reads start a little before now
            since = now - _OVERLAP
        elif changed:
            since = changed[-1].updated_at
        cutoff = (since - _OVERLAP).isoformat()
        for job_id in [k for k, v in sent.items() if v < cutoff]:
            del sent[job_id]
        return messages, time.monotonic() >= ends

    stream = _stream(state, owner, still_allowed, read, lambda: -1, _SHARED_POLL_S, lambda: None)
    async for message in stream:
        yield message


async def _stream(
    state: AppState,
    owner: str,
    still_allowed: Callable[[], bool],
    read: Callable[[], tuple[list[str], bool]],
    mark: Callable[[], int],
    poll: float,
    last_id: Callable[[], int | None],
) -> AsyncIterator[str]:
    """Messages from ``read()`` (on a worker thread) whenever ``mark()`` changes, and every
    ``poll`` seconds otherwise, until ``read`` says it is over, the token is revoked or the
    service stops (those last two say so, with ``last_id()``)."""
    seen, checked = -2, time.monotonic()
    last_read = checked
    try:
        while True:
            now = time.monotonic()
            recheck = now - checked >= _RECHECK_S
            if recheck:
                checked = now
                if not await asyncio.to_thread(still_allowed):
                    yield _sse(last_id(), "revoked", {"reason": "the token was revoked"})
                    return
            current = mark()
            if current != seen or recheck or now - last_read >= poll:
                seen, last_read = current, now
                # The store blocks: read it on a worker thread, never on the event loop.
                messages, over = await asyncio.to_thread(read)
                for message in messages:
                    yield message
                if over:
                    return
                if messages:
                    seen = -2  # a full page may have more behind it
                    continue
            if state.stopping:
                yield _sse(
                    last_id(),
                    "shutdown",
                    {"reason": "the service is stopping; reconnect with Last-Event-ID"},
                )
                return
            await asyncio.sleep(_IDLE_S)
    finally:
        state.streams.give(owner)
