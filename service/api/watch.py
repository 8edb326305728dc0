"""``GET /v1/events``: every change to the caller's jobs on one stream, for pages that list
many (one connection for a list of 200 jobs, never one a row)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request
from fastapi.responses import StreamingResponse

from .problems import problems
from .state import Caller, State
from .streams import jobs_stream, token_check

__all__ = ["router"]

router = APIRouter(tags=["jobs"])


@router.get(
    "/v1/events",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}}, **problems(429, 503)},
)
def jobs_events(
    state: State,
    request: Request,
    caller: Caller,
    seconds: Annotated[float, Query(ge=1, le=3600, description="How long it stays open.")] = 300,
) -> StreamingResponse:
    """Server-Sent Events: a ``job`` event (id, status, frames done and total, priority,
    activity, error, ``updated_at``) each time one of the caller's jobs changes (an admin's:
    anyone's), from a few seconds before the stream opened.

    Read the list (``GET /v1/jobs``) once, then follow this stream: a change made between
    the two is sent again, so none is lost. The stream ends after ``seconds`` (asking the
    client to reconnect within one, which EventSource does by itself: the changes of the few
    seconds before a stream opens are sent again, so none falls between two). It ends with
    ``shutdown`` when the service stops and ``revoked`` when its token is; it counts as one
    of the owner's event streams.
    """
    still_allowed = token_check(state, request)
    state.streams.take(caller.name)
    stream = jobs_stream(state, caller.name, caller.admin, still_allowed, seconds)
    return StreamingResponse(
        stream, media_type="text/event-stream", headers={"Cache-Control": "no-cache"}
    )
