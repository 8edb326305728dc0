"""The wrapper layer: the upload as the project's Y-up metres, centred on its bounding box.

The user's layers are never edited. ``asset.usda`` references the upload's root prim(s)
beneath ``/Asset``, whose two transform ops carry the whole correction::

    /Asset                      xformOp:translate:pivot   −(centre of the corrected bounds)
                                xformOp:transform:units   metersPerUnit × (Z up → Y up)
        <root prim(s)>          references the upload's root layer

A job that turns about the model's own origin (``"pivot": "origin"``) overrides the pivot
op with zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom

from ..rotation.quaternion import Array
from ..usd import PIVOT_OP, Scene
from .limits import AssetError

__all__ = [
    "ASSET_PRIM",
    "WRAPPER",
    "Normalised",
    "asset_scene",
    "units_matrix",
    "write_wrapper",
]

WRAPPER = "asset.usda"
ASSET_PRIM = "/Asset"
# Past every time sample a file may hold: its motion is read as it is at its start.
_HOLD_OFFSET = 1e9


@dataclass(frozen=True)
class Normalised:
    """What the wrapper made of the upload.

    Attributes
    ----------
    up_axis : str
        ``"Y"`` or ``"Z"``, as read (or as the upload said).
    meters_per_unit : float
    lower, upper : ndarray, shape (3,)
        Bounds in metres, Y up, about the model's own origin.
    center : ndarray, shape (3,)
        Their centre: the point the model turns about by default.
    warnings : list of str
    """

    up_axis: str
    meters_per_unit: float
    lower: Array
    upper: Array
    center: Array
    warnings: list[str]


def units_matrix(up_axis: str, meters_per_unit: float) -> Array:
    """The 4×4 (column vectors) taking a stage's units and up axis to metres, Y up.

    Examples
    --------
    >>> units_matrix("Z", 0.01) @ [0.0, 0.0, 100.0, 1.0]
    array([0., 1., 0., 1.])
    """
    matrix = np.eye(4) * meters_per_unit
    matrix[3, 3] = 1.0
    if up_axis == "Z":  # −90° about X: +Z goes to +Y, +Y to −Z
        matrix = matrix @ np.array(
            [[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, -1.0, 0, 0], [0, 0, 0, 1.0]]
        )
    return matrix


def _roots(stage: Usd.Stage) -> tuple[list[Usd.Prim], list[str]]:
    if stage.GetDefaultPrim():
        return [stage.GetDefaultPrim()], []
    roots = [p for p in stage.GetPseudoRoot().GetChildren() if p.IsDefined() and not p.IsAbstract()]
    notes = [f"no defaultPrim: all {len(roots)} root prims are used"] if len(roots) > 1 else []
    return roots, notes


def _bounds(stage: Usd.Stage) -> tuple[Array, Array]:
    cache = UsdGeom.BBoxCache(
        Usd.TimeCode.EarliestTime(), [UsdGeom.Tokens.default_, UsdGeom.Tokens.render]
    )
    box = cache.ComputeWorldBound(stage.GetPrimAtPath(ASSET_PRIM)).ComputeAlignedRange()
    if box.IsEmpty():
        raise AssetError("no geometry in it: nothing to render")
    lower, upper = np.array(box.GetMin()), np.array(box.GetMax())
    if not (np.isfinite(lower).all() and np.isfinite(upper).all()):
        raise AssetError("the model's bounds are not finite (NaN or infinite points)")
    return lower, upper


def write_wrapper(
    package: Path,
    root: str,
    *,
    up_axis: str | None = None,
    meters_per_unit: float | None = None,
    time_sampled: bool = False,
) -> Normalised:
    """Write :data:`WRAPPER` in ``package`` over the layer ``root``; ``up_axis`` and
    ``meters_per_unit`` override what the layer says.

    Raises
    ------
    AssetError
        No prim to reference, or a model with no finite extent.
    """
    source = Usd.Stage.Open(str(package / root), Usd.Stage.LoadAll)
    up = (up_axis or UsdGeom.GetStageUpAxis(source)).upper()
    scale = float(meters_per_unit or UsdGeom.GetStageMetersPerUnit(source))
    roots, warnings = _roots(source)
    if not roots:
        raise AssetError(f"layer {root}: no prim in it to render")
    if up != "Y" or scale != 1.0:
        warnings.append(f"converted from {up} up and {scale:g} m per unit to Y up in metres")
    if meters_per_unit is None and not source.HasAuthoredMetadata(UsdGeom.Tokens.metersPerUnit):
        warnings.append("metersPerUnit is not set: read as USD's fallback, centimetres")
    if time_sampled:
        warnings.append("time samples in the file are ignored: the drag or turntable moves it")
    if any(p.IsA(UsdGeom.PointInstancer) for p in source.Traverse()):
        warnings.append("point instancers are not rendered")
    stage = Usd.Stage.CreateNew(str(package / WRAPPER))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    asset = UsdGeom.Xform.Define(stage, ASSET_PRIM)
    stage.SetDefaultPrim(asset.GetPrim())
    pivot = asset.AddTranslateOp(opSuffix=PIVOT_OP.rsplit(":", 1)[-1])
    pivot.Set(Gf.Vec3d(0.0, 0.0, 0.0))
    asset.AddTransformOp(opSuffix="units").Set(Gf.Matrix4d(units_matrix(up, scale).T.tolist()))
    offset = Sdf.LayerOffset(_HOLD_OFFSET if time_sampled else 0.0)
    names: set[str] = set()
    for prim in roots:
        name = Tf.MakeValidIdentifier(prim.GetName())
        while name in names:
            name += "_"
        names.add(name)
        child = stage.DefinePrim(f"{ASSET_PRIM}/{name}")
        child.GetReferences().AddReference(f"./{root}", prim.GetPath(), offset)
    lower, upper = _bounds(stage)
    center = 0.5 * (lower + upper)
    pivot.Set(Gf.Vec3d(*(0.0 - center).tolist()))
    stage.GetRootLayer().Save()
    return Normalised(up, scale, lower, upper, center, warnings)


def asset_scene(package: Path, name: str) -> Scene:
    """The wrapper of an unpacked asset as a scene to animate."""
    return Scene(name, package / WRAPPER, model_prim=ASSET_PRIM)
