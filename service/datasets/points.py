"""The model's surface points, for a dataset's ``points3D``: drawn on its meshes by area,
coloured by the views that see them, and the nearest of them bounding its inverse depth."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pxr import Usd, UsdGeom

from ..rotation.quaternion import Array
from ..usd.geometry import mesh_arrays, transform_points, usd_matrix
from .cameras import FrameCamera, focal_length_px

__all__ = ["PointColours", "inverse_depth_scale", "surface_points"]

#: A point's depth may differ from the depth map's by this fraction and still be seen there.
_SEEN_TOLERANCE = 0.01
_GREY = 128
#: A pixel gives its colour to the points it sees where the surface covers most of it (its
#: straight colour is bounded by the covered surface beside it, so edges do not lighten it).
_COVERED = 0.5


def _in_camera(camera: FrameCamera, points: Array) -> Array:
    """``points`` (P, 3) in the camera's frame (OpenGL axes), shape (P, 3)."""
    homogeneous = np.c_[points, np.ones(len(points))]
    return (homogeneous @ np.linalg.inv(camera.camera_to_world).T)[:, :3]


def surface_points(stage: Usd.Stage, count: int, seed: int) -> Array:
    """``count`` points drawn uniformly (by area) on the model's meshes, world space, at the
    stage's first time code, shape (count, 3)."""
    code = Usd.TimeCode(stage.GetStartTimeCode())
    cache = UsdGeom.XformCache(code)
    triangles = []
    root = stage.GetPrimAtPath("/World/Object")
    for prim in Usd.PrimRange(root, Usd.TraverseInstanceProxies()):
        if (
            prim.IsA(UsdGeom.Mesh)
            and UsdGeom.Imageable(prim).ComputeVisibility(code) != "invisible"
        ):
            arrays = mesh_arrays(UsdGeom.Mesh(prim), code)
            world = transform_points(
                usd_matrix(cache.GetLocalToWorldTransform(prim)), arrays.points
            )
            triangles.append(world[arrays.faces])
    if not triangles:
        return np.zeros((0, 3))
    corners = np.concatenate(triangles)  # (T, 3, 3)
    areas = np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    rng = np.random.default_rng(seed)
    chosen = rng.choice(len(corners), size=count, p=areas / areas.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    a, b, c = corners[chosen, 0], corners[chosen, 1], corners[chosen, 2]
    return a + u[:, None] * (b - a) + v[:, None] * (c - a)


@dataclass
class PointColours:
    """Surface points coloured by the first view that sees each one where it is covered."""

    points: Array  # (P, 3)
    rgb: NDArray[np.uint8]  # (P, 3), grey until seen
    found: NDArray[np.bool_]  # (P,)

    @classmethod
    def unseen(cls, points: Array) -> PointColours:
        return cls(points, np.full((len(points), 3), _GREY, np.uint8), np.zeros(len(points), bool))

    def look(
        self, camera: FrameCamera, image: NDArray[np.uint8], depth: Array, alpha: Array
    ) -> None:
        local = (
            np.linalg.inv(camera.camera_to_world) @ np.c_[self.points, np.ones(len(self.points))].T
        ).T
        along = -local[:, 2]
        focal, (cx, cy) = focal_length_px(camera), camera.principal
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.floor(cx + focal * local[:, 0] / along)
            v = np.floor(cy - focal * local[:, 1] / along)
        inside = (
            (~self.found)
            & (along > 0)
            & (u >= 0)
            & (u < camera.width)
            & (v >= 0)
            & (v < camera.height)
        )
        index = np.flatnonzero(inside)
        x, y = u[index].astype(int), v[index].astype(int)
        seen = (np.abs(depth[y, x, 0] - along[index]) <= _SEEN_TOLERANCE * along[index]) & (
            alpha[y, x, 0] >= _COVERED
        )
        self.rgb[index[seen]] = image[y[seen], x[seen], :3]
        self.found[index[seen]] = True


def inverse_depth_scale(cameras: list[FrameCamera], points: Array) -> float:
    """``k`` of the inverse-depth PNGs: nine tenths of the nearest surface point's depth in
    any view, so that ``65536 · k / depth`` fits 16 bits with room for the points missed."""
    nearest = np.inf
    for camera in cameras:
        local = np.linalg.inv(camera.camera_to_world) @ np.c_[points, np.ones(len(points))].T
        along = -local[2]
        if (along > 0).any():
            nearest = min(nearest, float(along[along > 0].min()))
    return 0.9 * nearest if math.isfinite(nearest) else 1.0
