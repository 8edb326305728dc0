"""Service settings: where state lives, which cluster renders, how long jobs are kept, the limits."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..jobs.admission import Limits

__all__ = ["Limits", "Settings"]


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
    retries : int
        Times a failed chunk is tried again.
    retention_days : float or None
        Finished jobs older than this are deleted (and the oldest go first when the store
        passes ``limits.max_store_bytes``); None keeps every job until it is deleted.
    limits : Limits
    """

    data_dir: Path = Path("data")
    scheduler: str | None = None
    workers: int = 2
    chunk_size: int = 4
    retries: int = 2
    retention_days: float | None = None
    limits: Limits = field(default_factory=Limits)
