"""Batches: many turntables or orbits (scenes × render settings) submitted at once, followed
together."""

from __future__ import annotations

import functools
import json
from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Query, Response
from fastapi.responses import PlainTextResponse
from pydantic import BaseModel

from ..accounts import Principal
from ..jobs.admission import AdmissionError
from ..jobs.assets import ASSET_PREFIX
from ..jobs.models import BatchCreate, BatchPublic, JobStatus
from ..jobs.store import JobRow, NewJob
from ..jobs.submission import submit_once
from .jobs import (
    IdempotencyKey,
    admit,
    check_capacity_for,
    check_notify,
    job_public,
)
from .problems import Problem, problems
from .schema import json_body, request_body
from .state import AppState, Caller, RateLimited, State

__all__ = ["MAX_CATALOGUE", "in_batch", "router", "selected_scenes"]

#: Assets one catalogue batch may select.
MAX_CATALOGUE = 1000

router = APIRouter(prefix="/v1/batches", tags=["batches"], responses=problems(404, 422))


def batch_status(jobs: list[JobRow]) -> JobStatus:
    """Running while any job runs, queued while any waits, else how they ended (worst first)."""
    statuses = {job.status for job in jobs}
    for status in (JobStatus.running, JobStatus.queued, JobStatus.failed, JobStatus.canceled):
        if status in statuses:
            return status
    return JobStatus.succeeded


def _public(batch_id: str, jobs: list[JobRow]) -> BatchPublic:
    return BatchPublic(
        id=batch_id,
        status=batch_status(jobs),
        frames_total=sum(j.frames_total for j in jobs),
        frames_done=sum(j.frames_done for j in jobs),
        jobs=[job_public(j) for j in jobs],
    )


@router.post(
    "",
    status_code=202,
    response_model=BatchPublic,
    responses=problems(413, 429, 503, 507),
    openapi_extra=request_body(BatchCreate),
)
def submit_batch(
    request: Annotated[BatchCreate, json_body(BatchCreate)],
    state: State,
    caller: RateLimited,
    response: Response,
    idempotency_key: IdempotencyKey = None,
) -> BatchPublic:
    """Queue one turntable (or orbit) job per scene and render setting; each is priced as a
    job is."""
    owner, body = caller.name, request.model_dump(mode="json")

    def make() -> tuple[str, bool]:
        check_notify(state, request.notify)
        jobs, costs = request.jobs(selected_scenes(state, owner, request)), []
        for index, job in enumerate(jobs):
            try:
                costs.append(admit(state, owner, job))
            except AdmissionError as exc:
                raise in_batch(exc, request, index) from None
        check_capacity_for(state, owner, [cost.frames for cost in costs])
        specs = [
            NewJob(job.model_dump(mode="json"), job.kind, job.scene, job.priority, c.frames)
            for job, c in zip(jobs, costs, strict=True)
        ]
        return state.store.create_batch(body, specs, idempotency_key, owner)

    find = functools.partial(state.store.batch_by_idempotency_key, owner=owner)
    batch_id = submit_once(idempotency_key, body, find, make)
    state.runner.wake()
    response.headers["Location"] = f"/v1/batches/{batch_id}"
    listed = state.store.batch(batch_id)
    assert listed is not None
    return _public(batch_id, listed)


def selected_scenes(state: AppState, owner: str, request: BatchCreate) -> list[str] | None:
    """The ``asset:ID`` of each asset a catalogue batch selects (None: it names scenes)."""
    if request.assets is None:
        return None
    rows = state.assets.select(owner, request.assets.ids, request.assets.tags)
    if not rows:
        raise AdmissionError([("assets", "none of your assets has these ids or tags")])
    if len(rows) > MAX_CATALOGUE:
        message = f"{len(rows)} assets, more than {MAX_CATALOGUE} in one batch"
        raise AdmissionError([("assets", message)])
    return [f"{ASSET_PREFIX}{row.id}" for row in rows]


def in_batch(exc: AdmissionError, request: BatchCreate, index: int) -> AdmissionError:
    """A job's problem in the batch's words: ``scene`` → ``scenes[1]``, ``render`` → ``renders[0]``."""
    scene, render = divmod(index, len(request.renders))
    where = "assets" if request.assets is not None else "scenes"
    renamed = {"scene": f"{where}[{scene}]", "render": f"renders[{render}]"}
    problems_ = []
    for path, message in exc.problems:
        head, dot, rest = path.partition(".")
        problems_.append((renamed.get(head, head) + dot + rest, message))
    return AdmissionError(problems_)


class BatchListed(BaseModel):
    id: str
    status: JobStatus
    jobs: int
    frames_total: int
    frames_done: int
    created_at: datetime | None


class BatchPage(BaseModel):
    items: list[BatchListed]
    total: int
    limit: int
    offset: int


@router.get("", response_model=BatchPage)
def list_batches(
    state: State,
    caller: Caller,
    limit: Annotated[int, Query(ge=1, le=100)] = 20,
    offset: Annotated[int, Query(ge=0, le=2**31)] = 0,
) -> BatchPage:
    """The caller's batches (an admin's: everyone's), newest first, with their combined
    progress; ``GET /v1/batches/{id}`` lists one's jobs."""
    page, total = state.store.list_batches(None if caller.admin else caller.name, limit, offset)
    items = [
        BatchListed(
            id=batch_id,
            status=batch_status(jobs),
            jobs=len(jobs),
            frames_total=sum(j.frames_total for j in jobs),
            frames_done=sum(j.frames_done for j in jobs),
            created_at=min((j.created_at for j in jobs), default=None),
        )
        for batch_id, jobs in page
    ]
    return BatchPage(items=items, total=total, limit=limit, offset=offset)


@router.get("/{batch_id}", response_model=BatchPublic)
def get_batch(batch_id: str, state: State, caller: Caller) -> BatchPublic:
    """A batch's jobs and their combined progress."""
    return _public(batch_id, _batch(state, caller, batch_id))


def _batch(state: AppState, caller: Principal, batch_id: str) -> list[JobRow]:
    found = state.store.batch(batch_id, None if caller.admin else caller.name)
    if found is None:
        raise Problem(404, f"no batch {batch_id!r}")
    return found


@router.get(
    "/{batch_id}/manifest.jsonl",
    response_class=PlainTextResponse,
    responses={200: {"content": {"application/jsonl": {}}}},
)
def get_manifest(batch_id: str, state: State, caller: Caller) -> PlainTextResponse:
    """The batch's outputs as JSON Lines, one job (a catalogue's: one asset) a line: its
    scene, status, frames and links (the dataset's once it succeeded)."""
    lines = []
    for job in _batch(state, caller, batch_id):
        base = f"/v1/jobs/{job.id}"
        links = {"job": base, "frames": f"{base}/frames"}
        if job.status == JobStatus.succeeded and state.store.request(job.id).get("dataset"):
            links["dataset"] = f"{base}/dataset.zip"
        entry = {"scene": job.scene, "job": job.id, "status": job.status.value,
                 "frames_done": job.frames_done, "frames_total": job.frames_total,
                 "error": job.error, "links": links}  # fmt: skip
        lines.append(json.dumps(entry))
    return PlainTextResponse("\n".join(lines) + "\n", media_type="application/jsonl")


@router.post("/{batch_id}/retry", response_model=BatchPublic, responses=problems(429, 503, 507))
def retry_batch(batch_id: str, state: State, caller: RateLimited) -> BatchPublic:
    """Resume a batch: queue its failed and canceled jobs again (frames already rendered are
    kept); the others are left as they are."""
    jobs = _batch(state, caller, batch_id)
    ended = [j for j in jobs if j.status in (JobStatus.failed, JobStatus.canceled)]
    if ended:
        check_capacity_for(state, ended[0].owner, [0])
    for job in ended:
        state.store.requeue(job.id)
    state.runner.wake()
    return _public(batch_id, _batch(state, caller, batch_id))
