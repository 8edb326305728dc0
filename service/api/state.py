"""What the routes share, declared once as a dependency."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request

from ..jobs.artifacts import JobArtifacts
from ..jobs.retention import Retention
from ..jobs.runner import JobRunner
from ..jobs.store import JobRow, JobStore
from .problems import Problem
from .settings import Settings

__all__ = ["AppState", "Job", "State"]


@dataclass
class AppState:
    settings: Settings
    store: JobStore
    artifacts: JobArtifacts
    runner: JobRunner
    retention: Retention

    @property
    def stopping(self) -> bool:
        """True once the service has been asked to stop: it takes no new jobs."""
        return self.runner.stopping


def _state(request: Request) -> AppState:
    state: AppState = request.app.state.arcball
    return state


State = Annotated[AppState, Depends(_state)]


def _job(job_id: str, state: State) -> JobRow:
    job = state.store.get(job_id)
    if job is None:
        raise Problem(404, f"no job {job_id!r}")
    return job


Job = Annotated[JobRow, Depends(_job)]
