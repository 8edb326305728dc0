"""Job routes: submit, list, show, change priority, cancel, retry, follow events, read the log."""

from __future__ import annotations

import asyncio
import json
import math
from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import APIRouter, Header, Query, Request, Response
from fastapi.responses import PlainTextResponse, StreamingResponse
from pydantic import BaseModel, Field

from ..jobs.models import FramePublic, JobCreate, JobPublic, JobStatus
from ..jobs.store import JobRow
from ..motion import DragPathError, parse_drag_path, sample_orientations
from ..usd import shipped_scenes
from .catalog import drag_problem
from .problems import Problem
from .state import AppState, Job, State

__all__ = ["check_job", "frames_public", "job_public", "reused_key", "router"]

router = APIRouter(prefix="/v1/jobs", tags=["jobs"])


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
    }
    return JobPublic(
        links=links, **{k: getattr(job, k) for k in JobPublic.model_fields if k != "links"}
    )


def _frames_needed(request: JobCreate, max_samples: int) -> int:
    """Frames the job will render; a drag path is validated (once) on the way."""
    if request.turntable is not None:
        return request.turntable.frames
    assert request.drag is not None
    try:
        drag = parse_drag_path(request.drag, max_samples=max_samples)
    except DragPathError as exc:
        raise drag_problem(exc.problems, "drag") from None
    motion = sample_orientations(drag)
    return math.floor(motion.duration * request.animation.fps + 1e-9) + 1


def reused_key() -> Problem:
    """The answer to an ``Idempotency-Key`` sent again with another body."""
    return Problem(
        422,
        "Idempotency-Key: this key was used with a different request body",
        errors=[{"path": "Idempotency-Key", "message": "reused with a different body"}],
    )


def check_job(request: JobCreate, state: AppState) -> None:
    """Refuse what cannot run or would run too long, naming the field."""
    limits = state.settings.limits
    if request.scene not in shipped_scenes():
        raise Problem(
            422,
            f"scene: unknown scene {request.scene!r}",
            errors=[{"path": "scene", "message": f"use one of {', '.join(shipped_scenes())}"}],
        )
    render = request.render
    frames = _frames_needed(request, limits.max_samples)
    checks = [
        (
            frames <= limits.max_frames,
            "frames",
            f"{frames} frames, more than the limit of {limits.max_frames}",
        ),
        (
            render.width * render.height <= limits.max_pixels,
            "render",
            f"{render.width}×{render.height} pixels, more than {limits.max_pixels}",
        ),
        (
            render.spp <= limits.max_spp,
            "render.spp",
            f"{render.spp} spp, more than the limit of {limits.max_spp}",
        ),
    ]
    budget = render.width * render.height * render.spp * frames
    checks.append(
        (
            budget <= limits.max_budget,
            "render",
            f"pixels × spp × frames = {budget}, more than the budget of {limits.max_budget}",
        )
    )
    for ok, path, message in checks:
        if not ok:
            raise Problem(422, f"{path}: {message}", errors=[{"path": path, "message": message}])
    if state.store.count(JobStatus.queued) >= limits.max_queued:
        raise Problem(
            503,
            f"the queue is full ({limits.max_queued} jobs waiting); try again later",
            headers={"Retry-After": "30"},
        )


@router.post("", status_code=202, response_model=JobPublic)
def submit_job(
    request: JobCreate,
    state: State,
    response: Response,
    idempotency_key: Annotated[str | None, Header(max_length=200)] = None,
) -> JobPublic:
    """Queue a render job: a drag path (``drag``) or a turntable, on a shipped scene."""
    check_job(request, state)
    body = request.model_dump(mode="json")
    job, created = state.store.create(
        body, request.kind, request.scene, request.priority, idempotency_key
    )
    if not created and job.request != body:
        raise reused_key()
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
    status: JobStatus | None = None,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0)] = 0,
) -> JobPage:
    """Jobs, newest first, optionally of one status."""
    jobs, total = state.store.list_jobs(status, limit, offset)
    return JobPage(items=[job_public(j) for j in jobs], total=total, limit=limit, offset=offset)


@router.get("/{job_id}", response_model=JobPublic)
def get_job(job: Job) -> JobPublic:
    """One job and its progress."""
    return job_public(job)


class JobUpdate(BaseModel):
    priority: int = Field(ge=0, le=100)


@router.patch("/{job_id}", response_model=JobPublic)
def update_job(job: Job, update: JobUpdate, state: State) -> JobPublic:
    """Change the priority of a job that is still waiting."""
    changed = state.store.set_priority(job.id, update.priority)
    if changed is None:
        raise Problem(
            409, f"job {job.id} is {job.status.value}: only a queued job's priority can change"
        )
    return job_public(changed)


@router.post("/{job_id}/cancel", response_model=JobPublic)
def cancel_job(job: Job, state: State) -> JobPublic:
    """Cancel a queued job, or stop a running one's outstanding frames."""
    canceled = state.store.request_cancel(job.id)
    if canceled is None:
        raise Problem(409, f"job {job.id} has already {job.status.value}")
    return job_public(canceled)


@router.post("/{job_id}/retry", response_model=JobPublic)
def retry_job(job: Job, state: State) -> JobPublic:
    """Queue a failed or canceled job again; frames already rendered are kept."""
    if job.status not in (JobStatus.failed, JobStatus.canceled):
        raise Problem(
            409, f"job {job.id} is {job.status.value}: only failed or canceled jobs can be retried"
        )
    state.store.requeue(job.id)
    retried = state.store.get(job.id)
    assert retried is not None
    return job_public(retried)


async def _event_stream(
    request: Request, state: AppState, job_id: str, after: int
) -> AsyncIterator[str]:
    seq = after
    while True:
        for event in state.store.events_after(job_id, seq):
            seq = event.seq
            yield f"id: {event.seq}\nevent: {event.type}\ndata: {json.dumps(event.data)}\n\n"
        job = state.store.get(job_id)
        if job is None or (job.status.finished and not state.store.events_after(job_id, seq)):
            return
        if await request.is_disconnected():
            return
        await asyncio.sleep(0.2)


@router.get(
    "/{job_id}/events",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}}},
)
def job_events(
    job: Job,
    state: State,
    request: Request,
    last_event_id: Annotated[int | None, Header(ge=0)] = None,
) -> StreamingResponse:
    """Server-Sent Events: status, activity and per-frame progress; resume with ``Last-Event-ID``."""
    stream = _event_stream(request, state, job.id, last_event_id or 0)
    return StreamingResponse(
        stream, media_type="text/event-stream", headers={"Cache-Control": "no-cache"}
    )


@router.get("/{job_id}/log", response_class=PlainTextResponse)
def job_log(job: Job, state: State) -> str:
    """The job's events and each frame's errors, as text."""
    lines = [f"job {job.id} ({job.kind.value} on {job.scene}): {job.status.value}"]
    lines += [
        f"{e.seq:5d} {e.type}: {json.dumps(e.data)}" for e in state.store.events_after(job.id, 0)
    ]
    lines += [
        f"frame {f.index}: {f.status} after {f.attempts} attempt(s): {f.error}"
        for f in state.store.frames(job.id)
        if f.error
    ]
    return "\n".join(lines) + "\n"


def frames_public(job: JobRow, state: AppState) -> list[FramePublic]:
    return [
        FramePublic(
            index=f.index, status=f.status, attempts=f.attempts, exr=f.exr, png=f.png, error=f.error
        )
        for f in state.store.frames(job.id)
    ]
