"""What the service answers with, as typed models.

They mirror the service's OpenAPI schema (``JobPublic``, ``FrameListed``, ``BatchPublic``,
``JobPage``, ``Limits``, ``UsagePublic``); a test compares the two so that they cannot drift.
Fields the service adds later are ignored, so an older client keeps working.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import Any, Generic, Literal, TypeVar

from pydantic import BaseModel, ConfigDict

__all__ = [
    "Asset",
    "AssetPage",
    "Batch",
    "Event",
    "Frame",
    "Job",
    "JobPage",
    "Limits",
    "Page",
    "Usage",
]

T = TypeVar("T")

JobStatus = Literal["queued", "running", "succeeded", "failed", "canceled"]


class _Answer(BaseModel):
    model_config = ConfigDict(extra="ignore", frozen=True)


class Job(_Answer):
    """A job and its progress (``GET /v1/jobs/{id}``)."""

    id: str
    owner: str
    kind: Literal["drag", "turntable", "orbit", "views"]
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
    links: dict[str, str]

    @property
    def finished(self) -> bool:
        return self.status in ("succeeded", "failed", "canceled")


class Frame(_Answer):
    """One frame of a job: its status, the digests of its files and their links."""

    index: int
    status: Literal["pending", "running", "done", "failed"]
    attempts: int
    exr: str | None = None
    png: str | None = None
    error: str | None = None
    spp: int | None = None
    noise: float | None = None
    version: Literal["draft", "final"] | None = None
    links: dict[str, str]


class Page(_Answer, Generic[T]):
    """One page of a listing: ``items`` from ``offset`` on, of ``total`` in all."""

    items: list[T]
    total: int
    limit: int
    offset: int


JobPage = Page[Job]


class Batch(_Answer):
    id: str
    status: JobStatus
    frames_total: int
    frames_done: int
    jobs: list[Job]


class Limits(_Answer):
    """The limits the service holds every request to (``GET /v1/limits``)."""

    max_body_bytes: int
    max_samples: int
    max_motion_samples: int
    max_duration_s: float
    max_fps: float
    max_frames: int
    max_pixels: int
    max_spp: int
    max_budget: int
    max_queued: int
    max_running: int
    max_queued_per_owner: int | None = None
    max_running_per_owner: int | None = None
    max_frames_per_day: int | None = None
    max_requests_per_minute: int | None = None
    max_store_bytes: int | None = None
    max_upload_bytes: int
    max_upload_files: int
    max_upload_unpacked_bytes: int
    max_upload_ratio: float
    max_texture_pixels: int
    max_asset_triangles: int


class AssetBounds(_Answer):
    min: tuple[float, float, float]
    max: tuple[float, float, float]


class Asset(_Answer):
    """An uploaded model (``GET /v1/assets/{id}``); jobs name it by :attr:`scene`."""

    id: str
    scene: str
    name: str
    format: str
    bytes: int
    source_bytes: int
    triangles: int
    bounds: AssetBounds
    center: tuple[float, float, float]
    up_axis: Literal["Y", "Z"]
    meters_per_unit: float
    tags: list[str] = []
    warnings: list[str]
    validation: list[str]
    created_at: datetime
    links: dict[str, str]


AssetPage = Page[Asset]


class Usage(_Answer):
    """The caller's jobs, frames, assets and bytes against their quotas (``GET /v1/usage``)."""

    owner: str
    queued: int
    running: int
    frames_last_24h: int
    max_queued_per_owner: int | None
    max_running_per_owner: int | None
    max_frames_per_day: int | None
    assets: int = 0
    asset_bytes: int = 0
    job_file_bytes: int = 0
    max_assets_per_owner: int | None = None
    max_asset_bytes_per_owner: int | None = None
    store_bytes: int = 0
    max_store_bytes: int | None = None


@dataclass(frozen=True)
class Event:
    """One Server-Sent Event of a job: ``status``, ``activity``, ``progress``, ``frame-error``,
    ``webhook``, or ``shutdown`` when the service stops before the job ends."""

    id: int
    type: str
    data: dict[str, Any]
