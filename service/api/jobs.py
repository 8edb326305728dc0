"""Job routes: submit, list, show, change priority, cancel, retry, follow events, read the log."""

from __future__ import annotations

import functools
import json
from collections.abc import Iterator
from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, Header, Query, Request, Response
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, ConfigDict, Field

from ..accounts import check_quota
from ..accounts.quotas import DAY
from ..jobs.admission import AdmissionError, JobCost, admit_job, check_capacity
from ..jobs.assets import asset_id_of
from ..jobs.models import FramePublic, JobCreate, JobPublic, JobStatus, Notify
from ..jobs.store import FrameRow, JobRow
from ..jobs.submission import submit_once
from ..jobs.webhooks import target_problem
from ..jsontypes import JsonInt
from .problems import Problem, problems
from .schema import json_body, request_body
from .state import AppState, Caller, Job, RateLimited, State
from .streams import event_stream, token_check

__all__ = [
    "IdempotencyKey",
    "check_capacity_for",
    "check_notify",
    "frame_public",
    "frames_public",
    "job_public",
    "router",
]

router = APIRouter(prefix="/v1/jobs", tags=["jobs"], responses=problems(404, 422))

#: Larger offsets and event ids than any store will hold; SQLite integers stop at 2⁶³.
MAX_INDEX = 2**53


def job_public(job: JobRow) -> JobPublic:
    base = f"/v1/jobs/{job.id}"
    links = {
        "self": base,
        "events": f"{base}/events",
        "log": f"{base}/log",
        "frames": f"{base}/frames",
        "animation": f"{base}/animation.usda",
        "keyframes": f"{base}/keyframes.json",
        "zip": f"{base}/frames.zip",
        "contact_sheet": f"{base}/contact-sheet.png",
        "preview": f"{base}/preview.gif",
        "video": f"{base}/preview.mp4",
    }
    return JobPublic(**job.model_dump(exclude={"prepared"}), links=links)


def admit(state: AppState, owner: str, request: JobCreate) -> JobCost:
    """Price a job, once an uploaded model it names is known to be the owner's."""
    asset_id = asset_id_of(request.scene)
    if asset_id is not None and state.assets.get(asset_id, owner) is None:
        message = f"no asset {asset_id}: upload the model first (POST /v1/assets)"
        raise AdmissionError([("scene", message)])
    return admit_job(request, state.settings.limits)


def check_notify(state: AppState, notify: Notify | None) -> None:
    """Refuse a webhook to a host the service may not notify."""
    if notify is not None and (problem := target_problem(notify.url, state.settings.webhook_hosts)):
        raise AdmissionError([("notify.url", problem)])


def check_capacity_for(state: AppState, owner: str, frames: list[int]) -> None:
    """Refuse new jobs of ``frames`` frames each when the service stops or is full (after
    making room), or when they would take ``owner`` past a quota."""
    state.retention.make_room()  # deletes nothing unless retention is on and the store full
    limits = state.settings.limits
    check_capacity(
        queued=state.store.count(JobStatus.queued),
        adding=len(frames),
        store_bytes=state.store.stored_bytes(),
        limits=limits,
        stopping=state.stopping,
    )
    usage = state.store.usage(owner, datetime.now(UTC) - DAY)
    check_quota(
        owner=owner,
        queued=usage.queued,
        frames_today=usage.frames,
        oldest_today=usage.oldest,
        adding_jobs=len(frames),
        adding_frames=sum(frames),
        max_queued=limits.max_queued_per_owner,
        max_frames_per_day=limits.max_frames_per_day,
    )


IdempotencyKey = Annotated[
    str | None,
    Header(
        min_length=1,
        max_length=200,
        pattern=r"^[\x21-\x7e]+$",
        description="Send a request again with the same key to get the same job, not a second.",
    ),
]


@router.post(
    "",
    status_code=202,
    response_model=JobPublic,
    responses=problems(413, 422, 429, 503, 507),
    openapi_extra=request_body(JobCreate),
)
def submit_job(
    request: Annotated[JobCreate, json_body(JobCreate)],
    state: State,
    caller: RateLimited,
    response: Response,
    idempotency_key: IdempotencyKey = None,
) -> JobPublic:
    """Queue a render job: a drag path (``drag``), a turntable or an orbit of the camera, on a
    shipped scene or an uploaded model (``asset:ID``).

    The job is priced first (frames, pixels × spp × frames, a drag's duration with its
    spins) and refused with 422 naming the field when over a limit in ``/v1/limits``.
    """
    owner, body = caller.name, request.model_dump(mode="json")

    def make() -> tuple[JobRow, bool]:
        check_notify(state, request.notify)
        cost = admit(state, owner, request)
        check_capacity_for(state, owner, [cost.frames])
        kind, scene, priority = request.kind, request.scene, request.priority
        return state.store.create(body, kind, scene, priority, idempotency_key, owner, cost.frames)

    find = functools.partial(state.store.by_idempotency_key, owner=owner)
    job = submit_once(idempotency_key, body, find, make)
    state.runner.wake()
    response.headers["Location"] = f"/v1/jobs/{job.id}"
    return job_public(job)


class JobPage(BaseModel):
    items: list[JobPublic]
    total: int
    limit: int
    offset: int


@router.get("", response_model=JobPage)
def list_jobs(
    state: State,
    caller: Caller,
    status: JobStatus | None = None,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=MAX_INDEX)] = 0,
) -> JobPage:
    """The caller's jobs (an admin's: everyone's), newest first, optionally of one status."""
    owner = None if caller.admin else caller.name
    jobs, total = state.store.list_jobs(status, limit, offset, owner)
    return JobPage(items=[job_public(j) for j in jobs], total=total, limit=limit, offset=offset)


@router.get("/{job_id}", response_model=JobPublic)
def get_job(job: Job) -> JobPublic:
    """One job and its progress."""
    return job_public(job)


class JobUpdate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    priority: JsonInt = Field(ge=0, le=100)


@router.patch("/{job_id}", response_model=JobPublic, responses=problems(400, 409, 413))
def update_job(job: Job, update: JobUpdate, state: State) -> JobPublic:
    """Change a job's priority: a queued job's place in the queue, a running job's frames
    not yet started."""
    changed = state.store.set_priority(job.id, update.priority)
    if changed is None:
        raise Problem(
            409, f"job {job.id} is {job.status.value}: a finished job's priority cannot change"
        )
    return job_public(changed)


@router.post("/{job_id}/cancel", response_model=JobPublic, responses=problems(409))
def cancel_job(job: Job, state: State) -> JobPublic:
    """Cancel a queued job, or stop a running one's outstanding frames."""
    canceled = state.store.request_cancel(job.id)
    if canceled is None:
        raise Problem(409, f"job {job.id} has already {job.status.value}")
    if canceled.status is JobStatus.canceled:  # it was queued: no runner will announce it
        state.runner.canceled_in_queue(canceled)
    return job_public(canceled)


@router.post("/{job_id}/retry", response_model=JobPublic, responses=problems(409, 429, 503, 507))
def retry_job(job: Job, state: State, caller: RateLimited) -> JobPublic:
    """Queue a failed or canceled job again; frames already rendered are kept."""
    if job.status not in (JobStatus.failed, JobStatus.canceled):
        raise Problem(
            409, f"job {job.id} is {job.status.value}: only failed or canceled jobs can be retried"
        )
    check_capacity_for(state, job.owner, [0])  # its frames were counted when it was made
    requeued = state.store.requeue(job.id)
    if requeued is None:
        raise Problem(409, f"job {job.id} is no longer failed or canceled: it was not retried")
    state.runner.wake()
    return job_public(requeued)


@router.delete("/{job_id}", status_code=204, responses=problems(409))
def delete_job(job: Job, state: State) -> Response:
    """Delete a finished job: its files, events, and the frames no other job shares."""
    if not state.retention.delete(job.id):
        raise Problem(409, f"job {job.id} is {job.status.value}: cancel it first, then delete it")
    return Response(status_code=204)


@router.get(
    "/{job_id}/events",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}}, **problems(429, 503)},
)
def job_events(
    job: Job,
    state: State,
    request: Request,
    caller: Caller,
    last_event_id: Annotated[int | None, Header(ge=0, le=MAX_INDEX)] = None,
) -> StreamingResponse:
    """Server-Sent Events: status, activity and per-frame progress; resume with ``Last-Event-ID``.

    The stream ends after the job's last event; when the service stops, it ends with a
    ``shutdown`` event instead, and a client resumes from its last id once the service is back.
    A stream opened with a token that is then revoked ends with a ``revoked`` event. Each
    owner may hold ``max_event_streams_per_owner`` streams open (429 past it).
    """
    still_allowed = token_check(state, request)
    state.streams.take(caller.name)
    stream = event_stream(state, job.id, last_event_id or 0, caller.name, still_allowed)
    return StreamingResponse(
        stream, media_type="text/event-stream", headers={"Cache-Control": "no-cache"}
    )


def _log_lines(state: AppState, job: JobRow) -> Iterator[str]:
    yield f"job {job.id} ({job.kind.value} on {job.scene}): {job.status.value}\n"
    seq = 0
    while events := state.store.events_after(job.id, seq):
        seq = events[-1].seq
        yield "".join(f"{e.seq:5d} {e.type}: {json.dumps(e.data)}\n" for e in events)
    for frame in state.store.frames(job.id):
        if frame.error:
            yield f"frame {frame.index}: {frame.status} after {frame.attempts} attempt(s): {frame.error}\n"


@router.get(
    "/{job_id}/log",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/plain": {}}}},
)
def job_log(job: Job, state: State) -> StreamingResponse:
    """The job's events, every one of them, and each frame's errors, as text."""
    return StreamingResponse(_log_lines(state, job), media_type="text/plain; charset=utf-8")


def frame_public(frame: FrameRow) -> FramePublic:
    return FramePublic(
        index=frame.index,
        status=frame.status,
        attempts=frame.attempts,
        exr=frame.exr,
        png=frame.png,
        error=frame.error,
        spp=frame.spp,
        noise=frame.noise,
        version=frame.version,
    )


def frames_public(job: JobRow, state: AppState) -> list[FramePublic]:
    return [frame_public(f) for f in state.store.frames(job.id)]
