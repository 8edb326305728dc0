"""Where a job and its frames stand, and what kind of motion a job renders."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["FrameStatus", "JobKind", "JobStatus"]


class JobStatus(StrEnum):
    queued = "queued"
    running = "running"
    succeeded = "succeeded"
    failed = "failed"
    canceled = "canceled"

    @property
    def finished(self) -> bool:
        return self in (JobStatus.succeeded, JobStatus.failed, JobStatus.canceled)


class FrameStatus(StrEnum):
    pending = "pending"
    running = "running"
    done = "done"
    failed = "failed"


class JobKind(StrEnum):
    drag = "drag"
    turntable = "turntable"
    orbit = "orbit"
    views = "views"
