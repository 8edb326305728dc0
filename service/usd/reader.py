"""Reading animated transforms from any USD stage, ours or not."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from pxr import Gf, Usd, UsdGeom

from ..rotation.quaternion import Array

__all__ = ["StageAnimation", "animated_prims", "local_transform", "read_animation"]


@dataclass(frozen=True)
class StageAnimation:
    """Local-to-world transforms of a stage's moving prims at each time code.

    Attributes
    ----------
    time_codes : ndarray, shape (T,)
    transforms : dict of str to ndarray, shape (T, 4, 4)
        By prim path; matrices act on column vectors (``p' = M p``, translation in the last
        column), i.e. the transpose of USD's row-vector ``GfMatrix4d``.
    """

    time_codes: Array
    transforms: dict[str, Array]


def animated_prims(stage: Usd.Stage) -> list[Usd.Prim]:
    """Xformable prims whose local-to-world transform may change over time.

    A prim moves when its own transform is time-sampled or when any ancestor's is.
    """
    moving: list[Usd.Prim] = []
    moving_paths: set[str] = set()
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if not prim.IsA(UsdGeom.Xformable):
            continue
        parent = str(prim.GetParent().GetPath())
        if UsdGeom.Xformable(prim).TransformMightBeTimeVarying() or parent in moving_paths:
            moving.append(prim)
            moving_paths.add(str(prim.GetPath()))
    return moving


def _op_matrix(op: UsdGeom.XformOp, code: Usd.TimeCode) -> Gf.Matrix4d:
    if op.GetOpType() != UsdGeom.XformOp.TypeOrient:
        return op.GetOpTransform(code)
    # USD turns an orient value into a matrix through GfRotation, which takes the angle from
    # acos of the unnormalised real part. Between close keys GfSlerp lerps without
    # normalising, and that costs up to ~1e-3 rad near the identity; normalise first.
    q = op.Get(code)
    quat = Gf.Quatd(q.GetReal(), Gf.Vec3d(q.GetImaginary())).GetNormalized()
    matrix = Gf.Matrix4d(1.0).SetRotate(quat)
    return matrix.GetInverse() if op.IsInverseOp() else matrix


def local_transform(xformable: UsdGeom.Xformable, code: Usd.TimeCode) -> Gf.Matrix4d:
    """A prim's local transform (USD row-vector convention) at a time code, orient ops exact."""
    matrix = Gf.Matrix4d(1.0)
    for op in reversed(xformable.GetOrderedXformOps()):  # the last op applies first
        matrix = matrix * _op_matrix(op, code)
    return matrix


def read_animation(stage: Usd.Stage, time_codes: ArrayLike | None = None) -> StageAnimation:
    """Transforms of every moving prim at every time code.

    Static ancestors come from ``UsdGeom.XformCache``; the moving prims' own transforms are
    composed op by op (:func:`local_transform`).

    Parameters
    ----------
    stage : Usd.Stage
    time_codes : array_like, optional
        Defaults to every whole time code from the stage's start to its end.

    Returns
    -------
    StageAnimation
    """
    if time_codes is None:
        codes = np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 1.0)
    else:
        codes = np.asarray(time_codes, dtype=np.float64)
    prims = animated_prims(stage)  # parents before children
    static = UsdGeom.XformCache()
    transforms = {str(p.GetPath()): np.empty((len(codes), 4, 4)) for p in prims}
    for i, code in enumerate(codes.tolist()):
        world: dict[str, Gf.Matrix4d] = {}
        for prim in prims:
            xformable = UsdGeom.Xformable(prim)
            parent = prim.GetParent()
            if xformable.GetResetXformStack():
                parent_world = Gf.Matrix4d(1.0)
            else:
                parent_world = world.get(str(parent.GetPath())) or static.GetLocalToWorldTransform(
                    parent
                )
            matrix = local_transform(xformable, Usd.TimeCode(code)) * parent_world
            world[str(prim.GetPath())] = matrix
            transforms[str(prim.GetPath())][i] = np.array(matrix).T
    return StageAnimation(time_codes=codes, transforms=transforms)
