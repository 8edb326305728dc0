"""What one request may ask for: the limits ``GET /v1/limits`` shows and ``serve --limits``
sets, from a drag's samples to an upload's prims and a connection's headers."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from ..assets import IngestLimits
from ..motion import DEFAULT_MAX_SAMPLES

__all__ = ["Limits"]


class Limits(BaseModel):
    """What one request may ask for; ``GET /v1/limits`` shows them, ``serve --limits`` sets them."""

    model_config = ConfigDict(extra="forbid")

    max_body_bytes: int = Field(16 * 1024 * 1024, ge=1024)
    max_samples: int = Field(DEFAULT_MAX_SAMPLES, ge=1, description="Samples a drag path holds.")
    max_motion_samples: int = Field(
        2 * DEFAULT_MAX_SAMPLES,
        ge=1,
        description="Samples after spins are sampled (what reduction works on).",
    )
    max_duration_s: float = Field(3600.0, gt=0, description="Seconds of motion, spins included.")
    max_fps: float = Field(240.0, gt=0)
    max_frames: int = Field(2_000, ge=1, description="Frames of one job or keyframes answer.")
    max_pixels: int = Field(2048 * 2048, ge=1)
    max_spp: int = Field(4096, ge=1)
    max_budget: int = Field(256 * 256 * 64 * 2_000, ge=1, description="pixels × spp × frames")
    max_queued: int = Field(100, ge=1, description="Jobs waiting at once.")
    max_running: int = Field(4, ge=1, description="Jobs rendering at once.")
    max_queued_per_owner: int | None = Field(
        None, ge=1, description="Jobs one owner may have waiting (429 past it); None: no quota."
    )
    max_running_per_owner: int | None = Field(
        None, ge=1, description="Jobs of one owner rendering at once (the rest wait)."
    )
    max_frames_per_day: int | None = Field(
        None, ge=1, description="Frames one owner may ask for in 24 hours (429 past it)."
    )
    max_requests_per_minute: int | None = Field(
        None, ge=1, description="Requests one owner may make a minute to the routes that make work."
    )
    max_store_bytes: int | None = Field(
        None,
        ge=0,
        description="Bytes of frames, jobs' own files and assets in the store past which new "
        "jobs and uploads are refused (507).",
    )
    max_assets_per_owner: int | None = Field(
        None, ge=1, description="Uploaded models one owner may hold (429 past it); None: no quota."
    )
    max_asset_bytes_per_owner: int | None = Field(
        None,
        ge=1,
        description="Bytes of stored packages one owner's models may hold; None: no quota.",
    )
    max_upload_bytes: int = Field(
        IngestLimits.max_bytes, ge=1024, description="An asset upload as sent (413 past it)."
    )
    max_upload_files: int = Field(IngestLimits.max_files, ge=1, description="Members of a zip.")
    max_upload_unpacked_bytes: int = Field(
        IngestLimits.max_unpacked_bytes, ge=1024, description="A zip's members once inflated."
    )
    max_upload_ratio: float = Field(
        IngestLimits.max_ratio, ge=1, description="How much one zip member may inflate."
    )
    max_texture_pixels: int = Field(
        IngestLimits.max_texture_pixels, ge=1, description="Pixels of one texture of an upload."
    )
    max_asset_triangles: int = Field(
        IngestLimits.max_triangles, ge=1, description="Triangles of an uploaded model."
    )
    max_texture_values: int = Field(
        IngestLimits.max_texture_values,
        ge=1,
        description="Width × height × channels of all an upload's images together.",
    )
    max_prims: int = Field(
        IngestLimits.max_prims,
        ge=1,
        description="Prims an uploaded USD composes to, references and instances expanded.",
    )
    max_array_values: int = Field(
        IngestLimits.max_array_values,
        ge=1,
        description="Scalar values in an upload's arrays (a point is three).",
    )
    max_conversion_seconds: float = Field(
        IngestLimits.max_conversion_seconds,
        gt=0,
        le=3600,
        description="Seconds (wall clock and CPU) to check and convert one upload.",
    )
    max_conversion_memory_bytes: int = Field(
        IngestLimits.max_conversion_memory_bytes,
        ge=64 * 1024 * 1024,
        description="Memory of the child process that checks one upload.",
    )

    max_header_bytes: int = Field(
        64 * 1024, ge=4096, description="A request's headers (431 past it, and closed)."
    )
    max_header_seconds: float = Field(
        10.0, gt=0, description="Seconds a connection has to send a request's headers (408)."
    )
    max_body_stall_seconds: float = Field(
        10.0, gt=0, description="Seconds a request body may go without a byte (408)."
    )
    max_connections: int = Field(
        4096, ge=16, description="Connections open at once (503 for the next, and closed)."
    )
    max_event_streams: int = Field(
        512, ge=1, description="Event streams (SSE) open at once, of everyone (503 past it)."
    )
    max_event_streams_per_owner: int = Field(
        16, ge=1, description="Event streams (SSE) one owner may hold open (429 past it)."
    )

    def ingest_limits(self) -> IngestLimits:
        """The limits an upload is held to."""
        return IngestLimits(
            max_bytes=self.max_upload_bytes,
            max_files=self.max_upload_files,
            max_unpacked_bytes=self.max_upload_unpacked_bytes,
            max_ratio=self.max_upload_ratio,
            max_texture_pixels=self.max_texture_pixels,
            max_triangles=self.max_asset_triangles,
            max_texture_values=self.max_texture_values,
            max_prims=self.max_prims,
            max_array_values=self.max_array_values,
            max_conversion_seconds=self.max_conversion_seconds,
            max_conversion_memory_bytes=self.max_conversion_memory_bytes,
        )
