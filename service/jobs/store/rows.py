"""What the job state hands out and takes in: rows of jobs, frames and events, and the
request digest an idempotency key compares by."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from ..models import FrameStatus, JobBase, JobKind

__all__ = [
    "JOB_COLUMNS",
    "EventRow",
    "FrameRow",
    "JobRow",
    "NewJob",
    "StoredFrame",
    "Usage",
    "request_digest",
    "scoped",
    "utc_now",
]

JOB_COLUMNS = ", ".join(["prepared", *JobBase.model_fields])


def utc_now() -> str:
    return datetime.now(UTC).isoformat()


def scoped(owner: str, key: str) -> str:
    """An idempotency key as stored: each owner's keys are their own."""
    return f"{owner}\x1f{key}"


def request_digest(request: dict[str, Any]) -> str:
    """SHA-256 of a request in canonical JSON: an idempotency key's body compares by it."""
    canonical = json.dumps(request, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


class JobRow(JobBase):
    """A job as stored; ``prepared`` once its keyframes, USD and frame rows exist."""

    prepared: bool


@dataclass(frozen=True)
class FrameRow:
    index: int
    status: FrameStatus
    attempts: int
    exr: str | None
    png: str | None
    thumb: str | None
    error: str | None
    spp: int | None = None
    noise: float | None = None
    #: Which rendering its files are: ``draft`` (a progressive job's first look, while the
    #: frame is not done), ``final``, or None before either.
    version: str | None = None


@dataclass(frozen=True)
class StoredFrame:
    """A rendered frame's artifacts (digest → size in bytes, and which is which), the samples
    it took and its estimated noise."""

    index: int
    exr: str
    png: str | None
    thumb: str | None
    sizes: dict[str, int]
    spp: int | None = None
    noise: float | None = None


@dataclass(frozen=True)
class NewJob:
    """A job to make: its request, as admitted, and its price in frames."""

    request: dict[str, Any]
    kind: JobKind
    scene: str
    priority: int
    frames: int


@dataclass(frozen=True)
class Usage:
    """An owner's jobs now, and the frames they asked for in a window."""

    queued: int
    running: int
    frames: int
    oldest: datetime | None  # the first job in the window, for when it frees up


@dataclass(frozen=True)
class EventRow:
    seq: int
    type: str
    data: dict[str, Any]
