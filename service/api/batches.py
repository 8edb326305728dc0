"""Batches: many turntables (scenes × render settings) submitted at once, followed together."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Header, Response

from ..jobs.models import BatchCreate, BatchPublic, JobStatus
from ..jobs.store import JobRow
from .jobs import check_job, job_public, reused_key
from .problems import Problem
from .state import State

__all__ = ["router"]

router = APIRouter(prefix="/v1/batches", tags=["batches"])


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


@router.post("", status_code=202, response_model=BatchPublic)
def submit_batch(
    request: BatchCreate,
    state: State,
    response: Response,
    idempotency_key: Annotated[str | None, Header(max_length=200)] = None,
) -> BatchPublic:
    """Queue one turntable job per scene and render setting."""
    jobs = request.jobs()
    for job in jobs:
        check_job(job, state)
    if state.store.count(JobStatus.queued) + len(jobs) > state.settings.limits.max_queued:
        raise Problem(
            503,
            f"the queue cannot take {len(jobs)} more jobs; try again later",
            headers={"Retry-After": "30"},
        )
    body = request.model_dump(mode="json")
    specs = [(job.model_dump(mode="json"), job.scene, job.priority) for job in jobs]
    batch_id, stored, created = state.store.create_batch(body, specs, idempotency_key)
    if not created and stored != body:
        raise reused_key()
    response.headers["Location"] = f"/v1/batches/{batch_id}"
    listed = state.store.batch_jobs(batch_id)
    assert listed is not None
    return _public(batch_id, listed)


@router.get("/{batch_id}", response_model=BatchPublic)
def get_batch(batch_id: str, state: State) -> BatchPublic:
    """A batch's jobs and their combined progress."""
    jobs = state.store.batch_jobs(batch_id)
    if jobs is None:
        raise Problem(404, f"no batch {batch_id!r}")
    return _public(batch_id, jobs)
