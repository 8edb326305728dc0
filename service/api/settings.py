"""Service settings: where state lives, which cluster renders, and the limits of a job."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pydantic import BaseModel, ConfigDict

from ..motion import DEFAULT_MAX_SAMPLES

__all__ = ["Limits", "Settings"]


class Limits(BaseModel):
    """What one request may ask for; ``GET /v1/limits`` shows them, ``serve --limits`` sets them."""

    model_config = ConfigDict(extra="forbid")

    max_body_bytes: int = 16 * 1024 * 1024
    max_samples: int = DEFAULT_MAX_SAMPLES
    max_frames: int = 2_000
    max_pixels: int = 2048 * 2048
    max_spp: int = 4096
    max_budget: int = 256 * 256 * 64 * 2_000  # pixels × spp × frames
    max_queued: int = 100


@dataclass(frozen=True)
class Settings:
    """How ``arcball-render serve`` runs.

    Attributes
    ----------
    data_dir : Path
        ``jobs.sqlite3``, ``artifacts/`` (content-addressed frames) and ``jobs/ID/``.
    scheduler : str or None
        An existing Dask scheduler (``tcp://HOST:8786``); None starts a local cluster.
    workers : int
        Worker processes of the local cluster.
    chunk_size : int
        Frames per Dask task.
    """

    data_dir: Path = Path("data")
    scheduler: str | None = None
    workers: int = 2
    chunk_size: int = 4
    retries: int = 2
    limits: Limits = field(default_factory=Limits)
