"""What the requests take, typed: they mirror the service's ``JobCreate``, ``BatchCreate``
and ``RenderSettings`` (a test compares them), so that a type checker sees a misspelt field.

Every field is optional: the service fills what a request leaves out (the render settings
from their preset).
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any, Literal, TypedDict

__all__ = [
    "Action",
    "AnimationSettings",
    "BatchSettings",
    "DatasetSpec",
    "JobSettings",
    "Notify",
    "OrbitSpec",
    "RenderSettings",
    "TurntableSpec",
    "ViewsSpec",
]


class Action(StrEnum):
    """What ``POST /v1/jobs/{id}/{action}`` does to a job."""

    cancel = "cancel"
    retry = "retry"


class RenderSettings(TypedDict, total=False):
    """How each frame renders (``render``)."""

    preset: Literal["draft", "preview", "final"]
    width: int
    height: int
    spp: int
    max_depth: int
    aovs: list[Literal["depth", "normal", "albedo", "position", "instance", "object"]]
    denoise: bool
    integrator: Literal["clamped_path", "path"]
    sampler: Literal["multijitter", "independent", "orthogonal", "sobol", "zsobol"]
    clamp_indirect: float
    caustics: bool
    noise: float | None
    time_budget_s: float | None


class AnimationSettings(TypedDict, total=False):
    """How a drag becomes keyframes and frames (``animation``)."""

    fps: float
    tolerance_deg: float
    interpolation: Literal["slerp", "spline"]


class TurntableSpec(TypedDict, total=False):
    frames: int
    axis: tuple[float, float, float]
    degrees: float


class OrbitSpec(TypedDict, total=False):
    pattern: Literal["fibonacci", "hemisphere", "random", "spiral", "ring"]
    views: int
    seed: int
    elevation_deg: tuple[float, float]
    roll_deg: float
    ground: bool


class ViewsSpec(TypedDict, total=False):
    """Given cameras: exactly one of a nerfstudio ``transforms.json`` (as parsed JSON), a
    COLMAP model (``{"cameras": TEXT, "images": TEXT}``, or ``cameras_bin`` and
    ``images_bin`` in base64), or ``{"width", "height", "cameras": [{"camera_to_world",
    "fl_x", ...}]}``."""

    nerfstudio: dict[str, Any]
    colmap: dict[str, str]
    matrices: dict[str, Any]
    ground: bool


class DatasetSpec(TypedDict, total=False):
    format: list[Literal["nerfstudio", "nerf-synthetic", "colmap"]]
    split: tuple[float, float, float]
    seed: int
    points: int
    masks: bool
    depth: bool
    normals: bool
    instances: bool
    object_coordinates: bool
    semantics: dict[str, str]
    flow: bool
    alpha: Literal["straight", "premultiplied"]


class Notify(TypedDict, total=False):
    """A webhook told when the job ends."""

    url: str
    events: list[Literal["succeeded", "failed", "canceled"]]


class _Submission(TypedDict, total=False):
    """What jobs and batches both take."""

    pivot: Literal["center", "origin"]
    animation: AnimationSettings
    dataset: DatasetSpec
    priority: int
    notify: Notify


class JobSettings(_Submission, total=False):
    """What a job takes besides its motion and scene."""

    render: RenderSettings
    #: ``sky``, ``environment_strength``, ``background``, and ``randomize`` or ``per_view``.
    lighting: dict[str, Any]
    compare_modes: bool
    progressive: bool


class BatchSettings(_Submission, total=False):
    """What a batch takes besides its scenes: one job per scene and render setting."""

    turntable: TurntableSpec
    orbit: OrbitSpec
    renders: list[RenderSettings]
    #: Instead of scenes: ``{"ids": [...], "tags": [...]}`` of the caller's assets.
    assets: dict[str, list[str]]
