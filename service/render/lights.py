"""USD lights as Mitsuba emitters: what each becomes at a time code, and the parameters of a
distant or dome light that changes from frame to frame."""

from __future__ import annotations

from typing import Any

import numpy as np
from pxr import Usd, UsdLux

from ..rotation.quaternion import Array
from .sphere_light import sphere_light_mesh
from .variant import is_scalar

__all__ = ["SUPPORTED_LIGHTS", "light_changes", "light_dict", "light_update", "rgb"]

SUPPORTED_LIGHTS = (
    UsdLux.DistantLight,
    UsdLux.SphereLight,
    UsdLux.RectLight,
    UsdLux.DiskLight,
    UsdLux.DomeLight,
)


def _light_scale(light: UsdLux.LightAPI, code: Usd.TimeCode) -> Array:
    intensity = float(light.GetIntensityAttr().Get(code) or 0.0)
    exposure = float(light.GetExposureAttr().Get(code) or 0.0)
    color = np.asarray(light.GetColorAttr().Get(code) or (1.0, 1.0, 1.0), dtype=float)
    return intensity * 2.0**exposure * color


def light_changes(prim: Usd.Prim, moving_paths: set[str]) -> bool:
    """Whether a light's placement or strength changes from frame to frame."""
    light = UsdLux.LightAPI(prim)
    strength = (light.GetIntensityAttr(), light.GetExposureAttr(), light.GetColorAttr())
    return str(prim.GetPath()) in moving_paths or any(a.GetNumTimeSamples() > 1 for a in strength)


def light_update(mi: Any, prim: Usd.Prim, world: Array, code: Usd.TimeCode) -> dict[str, Any]:
    """The Mitsuba parameters of a distant or dome light at ``code`` (by their names under
    the light's key), for a light whose placement or strength changes per frame."""
    scale = _light_scale(UsdLux.LightAPI(prim), code)
    if prim.IsA(UsdLux.DistantLight):
        direction = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
        up = [0.0, 1.0, 0.0] if abs(direction[1]) < 0.99 else [1.0, 0.0, 0.0]
        to_world = mi.ScalarTransform4f().look_at(
            origin=[0, 0, 0], target=direction.tolist(), up=up
        )
        return {"to_world": to_world, "irradiance.value": mi.ScalarColor3f(*scale)}
    if prim.IsA(UsdLux.DomeLight) and UsdLux.DomeLight(prim).GetTextureFileAttr().Get():
        return {"to_world": mi.ScalarTransform4f(world.tolist()), "scale": float(np.mean(scale))}
    return {}


def rgb(value: Array) -> dict[str, Any]:
    return {"type": "rgb", "value": [float(c) for c in value]}


def light_dict(mi: Any, prim: Usd.Prim, world: Array, report: list[str], code: Usd.TimeCode) -> Any:
    T = mi.ScalarTransform4f
    to_world = T(world.tolist())
    flip = T().rotate([1, 0, 0], 180)  # Mitsuba's area shapes face +Z, USD's lights shine along −Z
    scale = _light_scale(UsdLux.LightAPI(prim), code)
    if prim.IsA(UsdLux.DistantLight):
        direction = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
        return {"type": "directional", "direction": direction.tolist(), "irradiance": rgb(scale)}
    if prim.IsA(UsdLux.SphereLight):
        radius = float(UsdLux.SphereLight(prim).GetRadiusAttr().Get() or 0.0)
        centre = world[:3, 3].tolist()
        if radius <= 0.0 or UsdLux.SphereLight(prim).GetTreatAsPointAttr().Get():
            return {"type": "point", "position": centre, "intensity": rgb(scale)}
        radius *= float(np.cbrt(abs(np.linalg.det(world[:3, :3]))))
        if is_scalar(mi):  # the mesh's emitter is written over Dr.Jit arrays
            return {
                "type": "sphere",
                "center": centre,
                "radius": radius,
                "emitter": {"type": "area", "radiance": rgb(scale)},
            }
        return sphere_light_mesh(centre, radius, scale)
    if prim.IsA(UsdLux.RectLight):
        rect = UsdLux.RectLight(prim)
        size = [float(rect.GetWidthAttr().Get()) / 2, float(rect.GetHeightAttr().Get()) / 2, 1.0]
        return {
            "type": "rectangle",
            "to_world": to_world @ T().scale(size) @ flip,
            "emitter": {"type": "area", "radiance": rgb(scale)},
        }
    if prim.IsA(UsdLux.DiskLight):
        radius = float(UsdLux.DiskLight(prim).GetRadiusAttr().Get())
        return {
            "type": "disk",
            "to_world": to_world @ T().scale([radius, radius, 1.0]) @ flip,
            "emitter": {"type": "area", "radiance": rgb(scale)},
        }
    if prim.IsA(UsdLux.DomeLight):
        texture = UsdLux.DomeLight(prim).GetTextureFileAttr().Get()
        if texture is not None and texture.resolvedPath:
            return {
                "type": "envmap",
                "filename": texture.resolvedPath,
                "scale": float(np.mean(scale)),
                "to_world": to_world,
            }
        return {"type": "constant", "radiance": rgb(scale)}
    report.append(f"{prim.GetPath()}: {prim.GetTypeName()} is not translated")
    return None
