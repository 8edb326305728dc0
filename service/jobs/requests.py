"""Render jobs as the API is asked for them (``JobCreate``, ``BatchCreate``) and the settings
they hold."""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..datasets.views import Views, ViewsError
from ..jsontypes import JsonBool, JsonFloat, JsonInt
from ..motion import (
    DEFAULT_FPS,
    DEFAULT_TOLERANCE_DEG,
    MAX_FPS,
    MAX_TOLERANCE_DEG,
    MIN_FPS,
    MIN_TOLERANCE_DEG,
    DragPath,
)
from ..motion.orbits import Pattern, orbit_directions
from ..render import MAX_SIZE, MAX_SPP, RenderOptions
from ..render.options import CLAMP_INDIRECT
from ..render.presets import DEFAULT_PRESET, PRESETS, PresetName
from ..rotation import unit_vector
from ..rotation.quaternion import Array
from .cameras import ViewsSpec
from .exports import DatasetSpec
from .lighting import LightingSpec
from .statuses import JobKind

__all__ = [
    "MAX_TURNTABLE_DEGREES",
    "TAG_PATTERN",
    "AnimationSettings",
    "AssetSelection",
    "BatchCreate",
    "DatasetSpec",
    "JobCreate",
    "Notify",
    "OrbitSpec",
    "RenderSettings",
    "Tag",
    "TurntableSpec",
]


#: A turntable turns at most a hundred times: its keys are at most 120° apart, so this
#: bounds them at 300.
MAX_TURNTABLE_DEGREES = 36_000.0

#: A shipped scene's name (``GET /v1/scenes`` lists them), or ``asset:ID`` for an upload.
SceneName = Annotated[
    str,
    Field(
        min_length=1,
        max_length=70,
        pattern=r"^([A-Za-z0-9_-]{1,64}|asset:[0-9a-f]{64})$",
        description="A shipped scene's name, or asset:ID for a model uploaded to /v1/assets.",
    ),
]
#: A label an owner gives their assets, to pick a catalogue by.
TAG_PATTERN = r"^[A-Za-z0-9_.:-]{1,64}$"
Tag = Annotated[str, Field(pattern=TAG_PATTERN)]
Pivot = Literal["center", "origin"]
_PIVOT = "What an uploaded model turns about: its bounding-box centre, or its own origin."


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class AnimationSettings(_Strict):
    """How a drag becomes keyframes and frames."""

    fps: JsonFloat = Field(DEFAULT_FPS, ge=MIN_FPS, le=MAX_FPS)
    tolerance_deg: JsonFloat = Field(
        DEFAULT_TOLERANCE_DEG, ge=MIN_TOLERANCE_DEG, le=MAX_TOLERANCE_DEG
    )
    interpolation: Literal["slerp", "spline"] = "slerp"


_FROM_PRESET = " Default: the preset's (shown: preview's)."


class RenderSettings(_Strict):
    """How frames are rendered: a preset, and any of its settings given explicitly."""

    preset: PresetName = Field(
        DEFAULT_PRESET,
        description="draft: seconds for a whole animation (8 spp, denoised); preview: clean "
        "frames at 48 spp; final: each frame to 2 % noise (at most 1 024 spp). spp, max_depth, denoise and noise "
        "given here win over the preset's; GET /v1/presets lists each preset's values.",
    )
    width: JsonInt = Field(256, ge=1, le=MAX_SIZE)
    height: JsonInt = Field(256, ge=1, le=MAX_SIZE)
    spp: JsonInt = Field(48, ge=1, le=MAX_SPP, description="Samples per pixel." + _FROM_PRESET)
    max_depth: JsonInt = Field(
        6, ge=1, le=64, description="Longest light path, in bounces." + _FROM_PRESET
    )
    aovs: list[Literal["depth", "normal", "albedo", "position", "instance", "object"]] = Field(
        default_factory=list,
        max_length=6,
        description="Layers in each EXR: depth (Z, along the view axis), normal (N, world "
        "space), position (P), instance (id: the mesh's, named by the EXR's "
        "arcball:instances) and object (the point in the model's box normalised as NOCS "
        "does) of the surface each pixel's centre sees, 0 where none, unfiltered; albedo, "
        "filtered like RGBA.",
    )
    denoise: JsonBool = Field(
        False, description="Denoise with Intel Open Image Denoise." + _FROM_PRESET
    )
    integrator: Literal["clamped_path", "path"] = Field(
        "clamped_path",
        description="clamped_path: firefly control; path: Mitsuba's, unbiased (for references).",
    )
    sampler: Literal["multijitter", "independent", "orthogonal", "sobol", "zsobol"] = Field(
        "multijitter",
        description="multijitter: stratified within each pixel (less noise at equal spp, which "
        "it may round up: 50 takes 56); independent: uniform random samples; orthogonal: "
        "stratified in every pair of dimensions, taking p² samples for a prime p (48 takes "
        "49, 50 takes 121); sobol: Owen-scrambled Sobol, any count as asked (powers of two "
        "stratify best); zsobol: the same, neighbouring pixels' samples stratified together "
        "(meant for blue noise, which the bench does not find in path-traced frames).",
    )
    clamp_indirect: JsonFloat = Field(
        CLAMP_INDIRECT,
        ge=0,
        le=1e6,
        description="Most light an indirect path may carry; 0: no clamping.",
    )
    caustics: JsonBool = Field(
        True, description="Follow glossy reflections after a diffuse bounce (clamped_path)."
    )
    noise: JsonFloat | None = Field(
        None,
        gt=0,
        le=1,
        description="Render each frame until its estimated relative RMS error is this low "
        "(spp is then the most it may take); null: exactly spp samples." + _FROM_PRESET,
    )
    time_budget_s: JsonFloat | None = Field(
        None, gt=0, le=600, description="Or until a frame has rendered this many seconds."
    )

    @model_validator(mode="after")
    def _fill_from_preset(self) -> RenderSettings:
        for name, value in PRESETS[self.preset].items():
            if name not in self.model_fields_set:
                setattr(self, name, value)
        return self

    def options(self) -> RenderOptions:
        return RenderOptions(
            width=self.width,
            height=self.height,
            spp=self.spp,
            max_depth=self.max_depth,
            aovs=tuple(dict.fromkeys(self.aovs)),
            denoise=self.denoise,
            png=True,
            integrator=self.integrator,
            sampler=self.sampler,
            clamp_indirect=self.clamp_indirect,
            caustics=self.caustics,
            noise=self.noise,
            time_budget_s=self.time_budget_s,
        )


class TurntableSpec(_Strict):
    """A constant-speed turn about a world axis."""

    frames: JsonInt = Field(48, ge=1, le=100_000)
    axis: tuple[JsonFloat, JsonFloat, JsonFloat] = (0.0, 1.0, 0.0)
    degrees: JsonFloat = Field(
        360.0, ge=-MAX_TURNTABLE_DEGREES, le=MAX_TURNTABLE_DEGREES, description="The whole turn."
    )

    @field_validator("axis")
    @classmethod
    def _axis_not_zero(cls, axis: tuple[float, float, float]) -> tuple[float, float, float]:
        if not any(axis):
            raise ValueError("the axis must not be the zero vector")
        x, y, z = unit_vector(axis).tolist()
        return x, y, z


class OrbitSpec(_Strict):
    """Viewpoints around a still model, one a frame: the camera moves, the model and its
    lights do not (what reconstruction methods such as NeRF assume)."""

    pattern: Pattern = Field(
        "fibonacci",
        description="fibonacci: even coverage of the elevation band; hemisphere: its part "
        "above the equator; random: uniform, from seed; spiral: from the band's top to its "
        "bottom (or the equator); ring: evenly spaced at the band's middle elevation.",
    )
    views: JsonInt = Field(50, ge=1, le=100_000)
    seed: JsonInt = Field(0, ge=0, le=2**32 - 1, description="For the random pattern.")
    elevation_deg: tuple[JsonFloat, JsonFloat] = Field(
        (-90.0, 90.0), description="The band's lowest and highest elevation above the XZ plane."
    )
    roll_deg: JsonFloat = Field(0.0, ge=-180, le=180, description="Each camera's roll.")
    ground: JsonBool = Field(
        False, description="Keep a shipped scene's ground (left out: views from below)."
    )

    @field_validator("elevation_deg")
    @classmethod
    def _band(cls, band: tuple[float, float]) -> tuple[float, float]:
        if not -90.0 <= band[0] <= band[1] <= 90.0:
            raise ValueError("use -90 <= lowest <= highest <= 90")
        return band

    def directions(self) -> Array:
        """The views' directions from the model's centre, shape (views, 3)."""
        return orbit_directions(
            self.pattern, self.views, seed=self.seed, elevation_deg=self.elevation_deg
        )


Ending = Literal["succeeded", "failed", "canceled"]
ENDINGS: tuple[Ending, ...] = ("succeeded", "failed", "canceled")


class Notify(_Strict):
    """A webhook: where to POST the job's event, and for which endings."""

    url: str = Field(
        min_length=1,
        max_length=2000,
        description="http:// or https://, on a host the service may notify (loopback, or "
        "one given by serve --webhook-host).",
    )
    events: list[Ending] = Field(default_factory=lambda: list(ENDINGS), min_length=1, max_length=3)


class JobCreate(_Strict):
    """A render job: a drag path, a turntable, an orbit or given views, on a shipped scene or
    an uploaded model."""

    drag: DragPath | None = Field(None, description="A drag path (docs/conventions.md).")
    turntable: TurntableSpec | None = None
    orbit: OrbitSpec | None = None
    views: ViewsSpec | None = Field(
        None,
        description="Given cameras, one frame each: a nerfstudio transforms.json, a COLMAP "
        "model or matrices. The frames take their size unless render.width and height give "
        "another of the same shape (the intrinsics are scaled to it).",
    )
    scene: SceneName
    pivot: Pivot = Field("center", description=_PIVOT)
    animation: AnimationSettings = Field(default_factory=AnimationSettings)
    render: RenderSettings = Field(default_factory=RenderSettings)
    priority: JsonInt = Field(50, ge=0, le=100, description="Higher runs first.")
    notify: Notify | None = Field(None, description="A webhook for when the job ends.")
    lighting: LightingSpec | None = Field(
        None,
        description="A shipped sky, its strength, the background, and per-view lighting and "
        "camera variation (randomize, or per_view: orbits and views only).",
    )
    dataset: DatasetSpec | None = Field(
        None,
        description="Export the frames for NeRF and Gaussian splatting (dataset.zip): "
        "camera-to-world poses in the model's coordinates, images with alpha, masks, "
        "surface points.",
    )
    compare_modes: JsonBool = Field(
        False,
        description="A drag's only: also render it under every mapping (shoemake, sphere, "
        "bell, holroyd) at thumbnail size, as compare-modes.png: one row per mapping, the "
        "same 8 frames in each column.",
    )
    progressive: JsonBool = Field(
        False,
        description="Render every frame as a draft first (the draft preset at this size, "
        "announced by draft events and served until the final frame replaces it), then "
        "each to its settings.",
    )

    @model_validator(mode="after")
    def _one_source(self) -> JobCreate:
        if [self.drag, self.turntable, self.orbit, self.views].count(None) != 3:
            raise ValueError("give exactly one of drag, turntable, orbit and views")
        if self.views is not None:
            views, render = self.views.views, self.render
            if not {"width", "height"} & render.model_fields_set:
                if max(views.width, views.height) > MAX_SIZE:
                    size = f"{views.width}×{views.height}"
                    raise ValueError(f"views: {size} images, larger than {MAX_SIZE} pixels")
                render.width, render.height = views.width, views.height
            try:
                views.scaled(render.width, render.height)
            except ViewsError as exc:
                raise ValueError(f"render: {exc}") from None
        self._check_lighting()
        return self

    def _check_lighting(self) -> None:
        lighting = self.lighting
        if lighting is None:
            return
        jitter = lighting.randomize is not None and (
            lighting.randomize.camera_distance or lighting.randomize.focal_length
        )
        views = self.orbit.views if self.orbit else len(self.views.views) if self.views else None
        if (jitter or lighting.per_view is not None) and views is None:
            raise ValueError("lighting: camera variation and per_view need an orbit or views")
        if lighting.per_view is not None and len(lighting.per_view) != views:
            raise ValueError(
                f"lighting.per_view: {len(lighting.per_view)} views for {views} frames"
            )

    def given_views(self) -> Views:
        """The views of a ``views`` job, at the size its frames render."""
        assert self.views is not None
        return self.views.views.scaled(self.render.width, self.render.height)

    def render_options(self) -> RenderOptions:
        """How the frames render: the render settings, with the AOVs the dataset needs."""
        options = self.render.options()
        if self.lighting is not None and self.lighting.background == "environment":
            options = replace(options, background=True)
        if self.dataset is None:
            return options
        return replace(options, aovs=tuple(dict.fromkeys(options.aovs + self.dataset.aovs)))

    @property
    def kind(self) -> JobKind:
        if self.drag is not None:
            return JobKind.drag
        if self.views is not None:
            return JobKind.views
        return JobKind.turntable if self.turntable is not None else JobKind.orbit


class AssetSelection(_Strict):
    """The caller's assets a batch renders: these ids, and those with any of these tags."""

    ids: list[Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")]] = Field(
        default_factory=list, max_length=1000
    )
    tags: list[Tag] = Field(default_factory=list, max_length=20)

    @model_validator(mode="after")
    def _some(self) -> AssetSelection:
        if not self.ids and not self.tags:
            raise ValueError("give ids or tags")
        return self


class BatchCreate(_Strict):
    """Many turntables, or orbits, at once: every scene (or selected asset) with every render
    setting."""

    scenes: list[SceneName] = Field(default_factory=list, max_length=50)
    assets: AssetSelection | None = Field(
        None,
        description="Instead of scenes: the caller's assets of these ids or tags, one job each "
        "(a catalogue; with dataset, a dataset each). At most 1 000.",
    )
    pivot: Pivot = Field("center", description=_PIVOT)
    turntable: TurntableSpec = Field(default_factory=TurntableSpec)
    orbit: OrbitSpec | None = Field(None, description="Orbits instead of turntables.")
    dataset: DatasetSpec | None = Field(None, description="A dataset.zip for each job.")
    animation: AnimationSettings = Field(default_factory=AnimationSettings)
    renders: list[RenderSettings] = Field(
        default_factory=lambda: [RenderSettings()], min_length=1, max_length=20
    )
    priority: JsonInt = Field(50, ge=0, le=100)
    notify: Notify | None = Field(None, description="A webhook for each of its jobs.")

    @model_validator(mode="after")
    def _scenes_or_assets(self) -> BatchCreate:
        if bool(self.scenes) == (self.assets is not None):
            raise ValueError("give scenes or assets, one of them")
        return self

    def jobs(self, scenes: list[str] | None = None) -> list[JobCreate]:
        """One job per scene (``scenes``: the selected assets' ``asset:ID``) and setting."""
        return [
            JobCreate(
                turntable=self.turntable if self.orbit is None else None,
                orbit=self.orbit,
                dataset=self.dataset,
                scene=scene,
                pivot=self.pivot,
                animation=self.animation,
                render=render,
                priority=self.priority,
                notify=self.notify,
            )
            for scene in (self.scenes if scenes is None else scenes)
            for render in self.renders
        ]
