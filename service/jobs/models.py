"""Render jobs as the API speaks them: requests (``JobCreate``, in :mod:`.requests`), answers
(``JobPublic``, in :mod:`.answers`) and statuses (:mod:`.statuses`), importable from here."""

from .answers import BatchPublic, FrameListed, FramePublic, JobBase, JobPublic
from .requests import (
    MAX_TURNTABLE_DEGREES,
    AnimationSettings,
    BatchCreate,
    DatasetSpec,
    JobCreate,
    Notify,
    OrbitSpec,
    RenderSettings,
    TurntableSpec,
)
from .statuses import FrameStatus, JobKind, JobStatus

__all__ = [
    "MAX_TURNTABLE_DEGREES",
    "AnimationSettings",
    "BatchCreate",
    "BatchPublic",
    "DatasetSpec",
    "FrameListed",
    "FramePublic",
    "FrameStatus",
    "JobBase",
    "JobCreate",
    "JobKind",
    "JobPublic",
    "JobStatus",
    "Notify",
    "OrbitSpec",
    "RenderSettings",
    "TurntableSpec",
]
