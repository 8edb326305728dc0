"""Batches: many turntables or orbits (scenes × render settings) submitted at once, followed
together."""

from __future__ import annotations

import functools
from typing import Annotated

from fastapi import APIRouter, Response

from ..jobs.admission import AdmissionError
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
from .state import Caller, RateLimited, State

__all__ = ["router"]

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
        jobs, costs = request.jobs(), []
        for index, job in enumerate(jobs):
            try:
                costs.append(admit(state, owner, job))
            except AdmissionError as exc:
                raise _in_batch(exc, request, index) from None
        check_capacity_for(state, owner, [cost.frames for cost in costs])
        specs = [
            NewJob(job.model_dump(mode="json"), job.kind, job.scene, job.priority, c.frames)
            for job, c in zip(jobs, costs, strict=True)
        ]
        return state.store.create_batch(body, specs, idempotency_key, owner)

    find = functools.partial(state.store.batch_by_idempotency_key, owner=owner)
    batch_id = submit_once(idempotency_key, body, find, make)
    response.headers["Location"] = f"/v1/batches/{batch_id}"
    listed = state.store.batch(batch_id)
    assert listed is not None
    return _public(batch_id, listed)


def _in_batch(exc: AdmissionError, request: BatchCreate, index: int) -> AdmissionError:
    """A job's problem in the batch's words: ``scene`` → ``scenes[1]``, ``render`` → ``renders[0]``."""
    scene, render = divmod(index, len(request.renders))
    renamed = {"scene": f"scenes[{scene}]", "render": f"renders[{render}]"}
    problems_ = []
    for path, message in exc.problems:
        head, dot, rest = path.partition(".")
        problems_.append((renamed.get(head, head) + dot + rest, message))
    return AdmissionError(problems_)


@router.get("/{batch_id}", response_model=BatchPublic)
def get_batch(batch_id: str, state: State, caller: Caller) -> BatchPublic:
    """A batch's jobs and their combined progress."""
    found = state.store.batch(batch_id, None if caller.admin else caller.name)
    if found is None:
        raise Problem(404, f"no batch {batch_id!r}")
    return _public(batch_id, found)
