"""Lighting set per frame: the dome's sky, turn and strength, and the key light's direction,
intensity and colour, authored as time samples on the stage's own lights (a dome and a
distant light, made where the stage has none)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

from ..rotation.quaternion import Array

__all__ = ["FrameLighting", "author_lighting", "kelvin_rgb", "lighting_at"]

_SKY, _KEY = "/World/Environment/Sky", "/World/Environment/Key"


@dataclass(frozen=True)
class FrameLighting:
    """Lighting per frame; a field left None keeps what the scene has.

    Attributes
    ----------
    sky : Path, optional
        An HDR or EXR latitude–longitude map for the dome.
    environment_strength : float, optional
        The dome's intensity.
    environment_rotation_deg : ndarray, shape (N,), optional
        The dome's turn about +Y.
    key_direction : ndarray, shape (N, 3), optional
        Unit vectors toward the key light.
    key_intensity : ndarray, shape (N,), optional
    key_color : ndarray, shape (N, 3), optional
        Linear RGB.
    """

    sky: Path | None = None
    environment_strength: float | None = None
    environment_rotation_deg: Array | None = None
    key_direction: Array | None = None
    key_intensity: Array | None = None
    key_color: Array | None = None


def _first(stage: Usd.Stage, kind: type) -> Usd.Prim | None:
    return next((p for p in stage.Traverse() if p.IsA(kind) and p.IsActive()), None)


def _dome(stage: Usd.Stage) -> UsdLux.DomeLight:
    prim = _first(stage, UsdLux.DomeLight)
    return UsdLux.DomeLight(prim) if prim else UsdLux.DomeLight.Define(stage, _SKY)


def _key(stage: Usd.Stage) -> UsdLux.DistantLight:
    prim = _first(stage, UsdLux.DistantLight)
    return UsdLux.DistantLight(prim) if prim else UsdLux.DistantLight.Define(stage, _KEY)


def _toward(direction: Array) -> Gf.Matrix4d:
    """A rotation whose +Z is ``direction``: a distant light shines along its −Z."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rows = np.eye(4)
    rows[0, :3], rows[1, :3], rows[2, :3] = x, y, z  # USD: row vectors
    return Gf.Matrix4d(rows.tolist())


def author_lighting(stage: Usd.Stage, lighting: FrameLighting) -> None:
    """Set ``lighting`` on the stage's dome and key light, one time sample per frame."""
    if lighting.sky is not None or lighting.environment_strength is not None:
        dome = _dome(stage)
        if lighting.sky is not None:
            where = str(lighting.sky) if lighting.sky.is_absolute() else f"./{lighting.sky}"
            dome.CreateTextureFileAttr().Set(Sdf.AssetPath(where))
            dome.CreateTextureFormatAttr(UsdLux.Tokens.latlong)
            dome.CreateColorAttr(Gf.Vec3f(1.0, 1.0, 1.0))
        strength = lighting.environment_strength
        if strength is None and lighting.sky is not None:
            strength = 1.0  # the map's own radiance, not a scene's dimmed uniform sky
        if strength is not None:
            dome.CreateIntensityAttr().Set(float(strength))
    if lighting.environment_rotation_deg is not None:
        dome = _dome(stage)
        turn = UsdGeom.Xformable(dome).AddRotateYOp(opSuffix="variation")
        for frame, degrees in enumerate(lighting.environment_rotation_deg):
            turn.Set(float(degrees), Usd.TimeCode(frame))
    if (
        lighting.key_direction is not None
        or lighting.key_intensity is not None
        or (lighting.key_color is not None)
    ):
        key = _key(stage)
        if lighting.key_direction is not None:
            xformable = UsdGeom.Xformable(key)
            xformable.ClearXformOpOrder()
            op = xformable.AddTransformOp(opSuffix="variation")
            for frame, direction in enumerate(lighting.key_direction):
                op.Set(_toward(np.asarray(direction, dtype=float)), Usd.TimeCode(frame))
        if lighting.key_intensity is not None:
            attribute = key.CreateIntensityAttr()
            for frame, value in enumerate(lighting.key_intensity):
                attribute.Set(float(value), Usd.TimeCode(frame))
        if lighting.key_color is not None:
            attribute = key.CreateColorAttr()
            for frame, rgb in enumerate(lighting.key_color):
                attribute.Set(Gf.Vec3f(*map(float, rgb)), Usd.TimeCode(frame))


def kelvin_rgb(kelvin: Array) -> Array:
    """Linear RGB of a black body at ``kelvin`` (1 000–40 000 K), normalised to its largest
    channel: Tanner Helland's fit to Mitchell Charity's table, shape (N, 3)."""
    t = np.clip(np.asarray(kelvin, dtype=float), 1000.0, 40000.0) / 100.0
    red = np.where(
        t <= 66, 255.0, 329.698727446 * np.power(np.maximum(t - 60, 1e-9), -0.1332047592)
    )
    green = np.where(
        t <= 66,
        99.4708025861 * np.log(t) - 161.1195681661,
        288.1221695283 * np.power(np.maximum(t - 60, 1e-9), -0.0755148492),
    )
    blue = np.where(
        t >= 66,
        255.0,
        np.where(t <= 19, 0.0, 138.5177312231 * np.log(np.maximum(t - 10, 1e-9)) - 305.0447927307),
    )
    srgb = np.clip(np.stack([red, green, blue], axis=-1), 0, 255) / 255.0
    linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    return linear / linear.max(axis=-1, keepdims=True)


def lighting_at(stage: Usd.Stage, frame: int) -> dict[str, object]:
    """What :func:`author_lighting` set at ``frame``, as JSON: the dome's turn and the key
    light's direction, intensity and colour (what of them varies); empty where nothing does."""
    code, found = Usd.TimeCode(frame), dict[str, object]()
    dome = _first(stage, UsdLux.DomeLight)
    if dome:
        turn = UsdGeom.Xformable(dome).GetXformOp(UsdGeom.XformOp.TypeRotateY, "variation")
        if turn:
            found["environment_rotation_deg"] = float(turn.Get(code))
    key = _first(stage, UsdLux.DistantLight)
    if key:
        placed = UsdGeom.Xformable(key).GetXformOp(UsdGeom.XformOp.TypeTransform, "variation")
        if placed:
            found["key_direction"] = [float(c) for c in np.array(placed.Get(code))[2, :3]]
        light = UsdLux.DistantLight(key)
        if light.GetIntensityAttr().GetNumTimeSamples():
            found["key_intensity"] = float(light.GetIntensityAttr().Get(code))
        if light.GetColorAttr().GetNumTimeSamples():
            found["key_color"] = [float(c) for c in light.GetColorAttr().Get(code)]
    return found
