"""Render jobs as the API answers with them (``JobPublic``, ``FramePublic``, ``BatchPublic``)."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from .statuses import FrameStatus, JobKind, JobStatus

__all__ = ["BatchPublic", "FrameListed", "FramePublic", "JobBase", "JobPublic"]


class FramePublic(BaseModel):
    index: int
    status: FrameStatus
    attempts: int = Field(description="Times a worker started rendering this frame.")
    exr: str | None = Field(None, description="SHA-256 of the EXR file.")
    png: str | None = Field(None, description="SHA-256 of the sRGB PNG.")
    error: str | None = None
    spp: int | None = Field(None, description="Samples per pixel it took, once rendered.")
    noise: float | None = Field(
        None, description="Its estimated relative RMS error (frames rendered to a target)."
    )
    version: Literal["draft", "final"] | None = Field(
        None,
        description="What its files are: a progressive job's draft, the final frame, or none.",
    )


class FrameListed(FramePublic):
    """A frame as ``GET /v1/jobs/{id}/frames`` lists it: with its download links once rendered."""

    links: dict[str, str]


class JobBase(BaseModel):
    """A job's fields, as the store keeps them and the API shows them."""

    model_config = ConfigDict(frozen=True)

    id: str
    owner: str
    kind: JobKind
    status: JobStatus
    cancel_requested: bool
    scene: str
    priority: int
    frames_total: int
    frames_done: int
    activity: str
    error: str | None
    created_at: datetime
    updated_at: datetime
    finished_at: datetime | None = None


class JobPublic(JobBase):
    links: dict[str, str]


class BatchPublic(BaseModel):
    id: str
    status: JobStatus
    frames_total: int
    frames_done: int
    jobs: list[JobPublic]
