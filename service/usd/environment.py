"""What an animation's stage holds beside the turning object: the environment (ground,
cameras, lights), the scene's own or defaults."""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

from ..rotation.quaternion import Array
from .cameras import framing_camera
from .scenes import PIVOT_OP, Scene

__all__ = [
    "ENVIRONMENT",
    "hide_ground",
    "pivot_at_origin",
    "user_environment",
]

ENVIRONMENT = "/World/Environment"
#: The rest of a user's file around the model prim it names (``FILE#/PRIM``).
REST = f"{ENVIRONMENT}/Rest"


def default_lights(stage: Usd.Stage, parent: str) -> None:
    key = UsdLux.DistantLight.Define(stage, f"{parent}/Key")
    key.CreateIntensityAttr(2.5)
    key.AddRotateXYZOp().Set(Gf.Vec3f(-45.0, 30.0, 0.0))
    sky = UsdLux.DomeLight.Define(stage, f"{parent}/Sky")
    sky.CreateIntensityAttr(0.4)


def pivot_at_origin(stage: Usd.Stage, scene: Scene) -> Array:
    """Zero the model's pivot op (an uploaded model's); return how far that moved it."""
    attribute = scene.model().GetAttribute(PIVOT_OP)
    value = attribute.Get() if attribute else None
    if value is None:
        return np.zeros(3)
    model = stage.GetPrimAtPath("/World/Object/Model")
    model.CreateAttribute(PIVOT_OP, Sdf.ValueTypeNames.Double3).Set(Gf.Vec3d(0.0, 0.0, 0.0))
    return -np.asarray(value, dtype=float)


def user_environment(
    stage: Usd.Stage, scene: Scene, asset: str, model_root: str, shift: Array
) -> list[str]:
    """Cameras and lights of a user's file, moved out of the turning object, or defaults.

    ``shift`` is how far the model was moved from where its file puts it (its pivot).
    """
    environment = ENVIRONMENT
    UsdGeom.Xform.Define(stage, environment)
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    notes: list[str] = []
    if scene.model_prim is not None:
        notes += _still_rest(stage, scene, asset, model_root, shift)
    inner = [p for p in scene.cameras() + scene.lights() if p.GetPath().HasPrefix(model_root)]
    for prim in inner:  # they would turn with the object: switch them off there…
        stage.OverridePrim(
            str(prim.GetPath()).replace(model_root, "/World/Object/Model", 1)
        ).SetActive(False)
    for prim in inner:  # …and bring them back, in place, outside it
        moved = stage.DefinePrim(f"{environment}/{prim.GetName()}")
        moved.GetReferences().AddReference(asset, prim.GetPath())
        xformable = UsdGeom.Xformable(moved)
        xformable.ClearXformOpOrder()
        moved_by = Gf.Matrix4d().SetTranslate(Gf.Vec3d(*shift.tolist()))
        xformable.AddTransformOp().Set(cache.GetLocalToWorldTransform(prim) * moved_by)
    if not scene.cameras():
        lower, upper = scene.bounds()
        framing_camera(stage, f"{environment}/Camera", lower + shift, upper + shift)
        notes.append("added a camera framing the model")
    if not scene.lights():
        default_lights(stage, environment)
        notes.append("added default lights")
    return notes


def _still_rest(
    stage: Usd.Stage, scene: Scene, asset: str, model_root: str, shift: Array
) -> list[str]:
    """The rest of a user's file around its named model prim, as a still environment:
    ``/World/Environment/Rest`` references the file's top prim with the model switched off
    there (it turns as ``/World/Object``), moved as the model was."""
    top = Sdf.Path(model_root).GetPrefixes()[0]
    if top == Sdf.Path(model_root):  # the model is the whole file (an upload's): no rest
        return []
    rest = stage.DefinePrim(f"{REST}")
    rest.GetReferences().AddReference(asset, top)
    stage.OverridePrim(f"{REST}{model_root[len(str(top)) :]}").SetActive(False)
    if np.any(shift):
        UsdGeom.Xformable(rest).AddTranslateOp(opSuffix="rest").Set(Gf.Vec3d(*shift.tolist()))
    parent = scene.stage.GetPrimAtPath(model_root).GetParent()
    placed = UsdGeom.XformCache(Usd.TimeCode.Default()).GetLocalToWorldTransform(parent)
    if parent and not Gf.IsClose(placed, Gf.Matrix4d(1.0), 1e-9):
        return [
            f"{model_root}'s parents move it in its file: it turns where its own transform puts it"
        ]
    return []


def hide_ground(stage: Usd.Stage) -> None:
    """Leave out what stands under the model: a shipped scene's ground, or the geometry of
    the rest of a user's file (its lights and cameras stay)."""
    floor = stage.GetPrimAtPath(f"{ENVIRONMENT}/Ground")
    if floor:
        floor.SetActive(False)
    rest = stage.GetPrimAtPath(REST)
    if rest:
        for prim in Usd.PrimRange(rest):
            if prim.IsA(UsdGeom.Gprim):
                prim.SetActive(False)
