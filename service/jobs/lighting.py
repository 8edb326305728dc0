"""A job's lighting (``"lighting": …``): a shipped sky for the dome, its turn and strength,
what the camera sees behind the model, and seeded per-view randomisation of the dome's turn,
the key light and the camera, or the values of each view given outright."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

from ..jsontypes import JsonFloat, JsonInt
from ..usd import SCENES_DIR
from ..usd.lighting import FrameLighting, kelvin_rgb

__all__ = ["SKIES", "LightingSpec", "Randomize", "ViewLighting"]

#: The skies shipped in ``scenes/skies/`` (latitude–longitude EXRs).
SKIES = ("studio", "sunset")
Sky = Literal["studio", "sunset"]
Range = tuple[JsonFloat, JsonFloat]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _ordered(value: tuple[float, float] | None, low: float, high: float) -> None:
    if value is None:
        return
    if value[0] > value[1]:
        raise ValueError(f"[{value[0]:g}, {value[1]:g}] is reversed: give [lowest, highest]")
    if value[0] < low or value[1] > high:
        raise ValueError(f"[{value[0]:g}, {value[1]:g}] is outside [{low:g}, {high:g}]")


_BOUNDS = {
    "environment_rotation_deg": (-3600.0, 3600.0),
    "key_azimuth_deg": (-3600.0, 3600.0),
    "key_elevation_deg": (-90.0, 90.0),
    "key_intensity": (0.0, 1e4),
    "key_temperature_k": (1000.0, 40000.0),
    "camera_distance": (0.1, 10.0),
    "focal_length": (0.1, 10.0),
}


class Randomize(_Strict):
    """Ranges each view draws from, uniformly, from ``seed``; each part optional."""

    seed: JsonInt = Field(0, ge=0, le=2**32 - 1)
    environment_rotation_deg: Range | None = Field(None, description="The dome's turn about +Y.")
    key_azimuth_deg: Range | None = Field(None, description="The key light's, about +Y from +Z.")
    key_elevation_deg: Range | None = Field(None, description="Above the XZ plane.")
    key_intensity: Range | None = None
    key_temperature_k: Range | None = Field(None, description="Its colour, as a black body's.")
    camera_distance: Range | None = Field(None, description="Times the camera's distance.")
    focal_length: Range | None = Field(None, description="Times the camera's focal length.")

    @field_validator(*_BOUNDS)
    @classmethod
    def _range(
        cls, value: tuple[float, float] | None, info: ValidationInfo
    ) -> tuple[float, float] | None:
        _ordered(value, *_BOUNDS[str(info.field_name)])
        return value


class ViewLighting(_Strict):
    """One view's values, as a dataset records them (``transforms.json``'s ``lighting``)."""

    environment_rotation_deg: JsonFloat | None = None
    key_direction: tuple[JsonFloat, JsonFloat, JsonFloat] | None = None
    key_intensity: JsonFloat | None = Field(None, ge=0, le=1e4)
    key_color: tuple[JsonFloat, JsonFloat, JsonFloat] | None = None

    @field_validator("key_direction")
    @classmethod
    def _not_zero(
        cls, value: tuple[float, float, float] | None
    ) -> tuple[float, float, float] | None:
        if value is not None and not any(value):
            raise ValueError("the direction must not be the zero vector")
        return value


class LightingSpec(_Strict):
    sky: Sky | None = Field(None, description="A shipped sky for the dome; null: the scene's.")
    environment_strength: JsonFloat | None = Field(
        None, ge=0, le=1e4, description="The dome's intensity; default: the scene's, 1 with a sky."
    )
    background: Literal["transparent", "environment"] = Field(
        "transparent",
        description="What the camera sees where the model is not: nothing (alpha 0) or the dome.",
    )
    randomize: Randomize | None = None
    per_view: list[ViewLighting] | None = Field(
        None, max_length=100_000, description="Each view's values, one per frame, instead."
    )

    @model_validator(mode="after")
    def _one_way(self) -> LightingSpec:
        if self.randomize is not None and self.per_view is not None:
            raise ValueError("give randomize or per_view, not both")
        for name in ViewLighting.model_fields:
            given = {getattr(v, name) is None for v in self.per_view or []}
            if len(given) > 1:
                raise ValueError(f"per_view: give {name} for every view or for none")
        return self

    def frames(self, count: int, folder: Path) -> tuple[FrameLighting, np.ndarray | None]:
        """The lighting of ``count`` frames (its sky copied into ``folder``) and the camera's
        jitter, shape (2, count) (distance and focal factors), or None."""
        sky = None
        if self.sky is not None:
            sky = folder / "skies" / f"{self.sky}.exr"
            sky.parent.mkdir(parents=True, exist_ok=True)
            sky.write_bytes((SCENES_DIR / "skies" / f"{self.sky}.exr").read_bytes())
            sky = Path("skies") / sky.name
        if self.per_view is not None:
            return self._given(count, sky), None
        spec = self.randomize
        if spec is None:
            return FrameLighting(sky=sky, environment_strength=self.environment_strength), None
        rng = np.random.default_rng(spec.seed)

        def draw(span: tuple[float, float] | None) -> np.ndarray | None:
            return None if span is None else rng.uniform(span[0], span[1], count)

        rotation, azimuth, elevation = (draw(spec.environment_rotation_deg),
                                        draw(spec.key_azimuth_deg), draw(spec.key_elevation_deg))  # fmt: skip
        intensity, kelvin = draw(spec.key_intensity), draw(spec.key_temperature_k)
        distance, focal = draw(spec.camera_distance), draw(spec.focal_length)
        direction = None
        if azimuth is not None or elevation is not None:
            a = np.radians(azimuth if azimuth is not None else np.full(count, 35.0))
            e = np.radians(elevation if elevation is not None else np.full(count, 50.0))
            direction = np.stack([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)], axis=-1)
        lighting = FrameLighting(sky, self.environment_strength, rotation, direction, intensity,
                                 None if kelvin is None else kelvin_rgb(kelvin))  # fmt: skip
        jitter = None
        if distance is not None or focal is not None:
            ones = np.ones(count)
            jitter = np.stack(
                [ones if distance is None else distance, ones if focal is None else focal]
            )
        return lighting, jitter

    def _given(self, count: int, sky: Path | None) -> FrameLighting:
        views = self.per_view or []
        if len(views) != count:
            raise ValueError(f"lighting.per_view has {len(views)} views for {count} frames")

        def column(name: str) -> np.ndarray | None:
            values = [getattr(v, name) for v in views]
            return None if values[0] is None else np.asarray(values, dtype=float)

        direction = column("key_direction")
        return FrameLighting(
            sky,
            self.environment_strength,
            column("environment_rotation_deg"),
            None
            if direction is None
            else direction / np.linalg.norm(direction, axis=1, keepdims=True),
            column("key_intensity"),
            column("key_color"),
        )
