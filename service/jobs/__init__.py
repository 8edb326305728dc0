"""Render jobs: their models, durable state (SQLite), artifacts, and the runner on Dask."""

from .artifacts import ArtifactStore
from .models import (
    AnimationSettings,
    JobCreate,
    JobKind,
    JobPublic,
    JobStatus,
    RenderSettings,
    TurntableSpec,
)
from .runner import JobRunner
from .store import JobStore

__all__ = [
    "AnimationSettings",
    "ArtifactStore",
    "JobCreate",
    "JobKind",
    "JobPublic",
    "JobRunner",
    "JobStatus",
    "JobStore",
    "RenderSettings",
    "TurntableSpec",
]
