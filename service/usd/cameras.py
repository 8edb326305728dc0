"""Cameras an animation's stage renders through: one framing the model when its scene has
none, and ``/World/OrbitCamera`` moved per frame for an orbit or a turn carried by the camera."""

from __future__ import annotations

import math

import numpy as np
from pxr import Gf, Usd, UsdGeom

from ..motion.orbits import orbit_poses
from ..rotation import matrix_from_quaternion
from ..rotation.quaternion import Array

__all__ = [
    "DEFAULT_FOV_DEG",
    "ORBIT_CAMERA",
    "author_camera_motion",
    "author_orbit",
    "author_views",
    "define_camera",
    "framing_camera",
    "jitter_camera",
    "turning_radius",
]

DEFAULT_FOV_DEG = 30.0
#: The camera an orbit, or a turn moved onto the camera, renders through.
ORBIT_CAMERA = "/World/OrbitCamera"
_APERTURE_MM = 24.0


def turning_radius(lower: Array, upper: Array) -> float:
    """The radius about the origin of the sphere a box stays in however it turns."""
    corners = np.array(
        [
            [x, y, z]
            for x in (lower[0], upper[0])
            for y in (lower[1], upper[1])
            for z in (lower[2], upper[2])
        ]
    )
    return float(np.max(np.linalg.norm(corners, axis=1))) or 1.0


def framing_camera(stage: Usd.Stage, path: str, lower: Array, upper: Array) -> None:
    """A camera on +Z looking down −Z that sees the model's bounds in every orientation."""
    radius = turning_radius(lower, upper)
    camera, distance = define_camera(stage, path, radius, DEFAULT_FOV_DEG)
    camera.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, distance))


def define_camera(
    stage: Usd.Stage, path: str, radius: float, fov_deg: float, distance: float | None = None
) -> tuple[UsdGeom.Camera, float]:
    """A square-aperture perspective camera of ``fov_deg`` at ``path``, and the distance from
    which a sphere of ``radius`` fits its view cone (or the ``distance`` given); its clipping
    range holds the sphere seen from there."""
    half_fov = math.radians(fov_deg) / 2
    distance = 1.05 * radius / math.sin(half_fov) if distance is None else distance
    camera = UsdGeom.Camera.Define(stage, path)
    camera.CreateProjectionAttr(UsdGeom.Tokens.perspective)
    camera.CreateHorizontalApertureAttr(_APERTURE_MM)
    camera.CreateVerticalApertureAttr(_APERTURE_MM)
    camera.CreateFocalLengthAttr(_APERTURE_MM / (2 * math.tan(half_fov)))
    camera.CreateClippingRangeAttr(
        Gf.Vec2f(max(distance - 1.5 * radius, 1e-3 * distance), distance + 1.5 * radius)
    )
    return camera, distance


def retire_cameras(stage: Usd.Stage) -> tuple[float, Array]:
    """Deactivate the stage's cameras; return the first one's horizontal field of view in
    degrees and its camera-to-world matrix (column vectors)."""
    cameras = [p for p in stage.Traverse() if p.IsA(UsdGeom.Camera)]
    fov, to_world = DEFAULT_FOV_DEG, np.eye(4)
    if cameras:
        gf = UsdGeom.Camera(cameras[0]).GetCamera(Usd.TimeCode.Default())
        fov = math.degrees(2.0 * math.atan(gf.horizontalAperture / (2.0 * gf.focalLength)))
        to_world = np.array(gf.transform, dtype=np.float64).T  # USD: row vectors
    for prim in cameras:
        prim.SetActive(False)
    return fov, to_world


def object_bounds(stage: Usd.Stage) -> tuple[Array, Array]:
    bounds = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_])
    box = bounds.ComputeWorldBound(stage.GetPrimAtPath("/World/Object")).ComputeAlignedRange()
    return np.array(box.GetMin()), np.array(box.GetMax())


def author_poses(camera: UsdGeom.Camera, poses: Array) -> int:
    """One time sample per frame of ``poses`` (camera-to-world, shape (N, 4, 4))."""
    op = camera.AddTransformOp()
    for frame, pose in enumerate(poses):
        op.Set(Gf.Matrix4d(pose.T.tolist()), Usd.TimeCode(frame))  # USD: row vectors
    return len(poses)


def author_orbit(stage: Usd.Stage, directions: Array, roll_deg: float) -> tuple[int, list[str]]:
    fov, _ = retire_cameras(stage)
    lower, upper = object_bounds(stage)
    centre, radius = (lower + upper) / 2, float(np.linalg.norm(upper - lower)) / 2 or 1.0
    camera, distance = define_camera(stage, ORBIT_CAMERA, radius, fov)
    return author_poses(camera, orbit_poses(directions, centre, distance, roll_deg)), []


def _unseen(
    poses: Array, focal: Array, principal: Array, size: Array, centre: Array, radius: float
) -> list[int]:
    """The views whose frustum misses the sphere (``centre``, ``radius``) altogether."""
    local = (np.linalg.inv(poses) @ np.append(centre, 1.0))[:, :3]
    x, y, depth = local[:, 0], local[:, 1], -local[:, 2]
    # Each side plane through the eye: the signed distance past it, where > radius is outside.
    left, right = principal[:, 0] / focal, (size[0] - principal[:, 0]) / focal
    top, bottom = principal[:, 1] / focal, (size[1] - principal[:, 1]) / focal
    outside = (
        (depth < -radius)
        | ((x - right * depth) / np.hypot(1.0, right) > radius)
        | ((-x - left * depth) / np.hypot(1.0, left) > radius)
        | ((y - top * depth) / np.hypot(1.0, top) > radius)
        | ((-y - bottom * depth) / np.hypot(1.0, bottom) > radius)
    )
    return [int(i) for i in np.flatnonzero(outside)]


def author_views(
    stage: Usd.Stage, poses: Array, focal: Array, principal: Array, size: tuple[int, int]
) -> tuple[int, list[str]]:
    """``/World/OrbitCamera`` at each given view: its pose, focal length and principal point
    (pixels of an image of ``size``) sampled per frame, the aperture of the image's shape.

    Raises
    ------
    ValueError
        Naming the first view that sees nothing of the model.
    """
    retire_cameras(stage)
    lower, upper = object_bounds(stage)
    centre, radius = (lower + upper) / 2, float(np.linalg.norm(upper - lower)) / 2 or 1.0
    width, height = size
    unseen = _unseen(poses, focal, principal, np.array(size, dtype=float), centre, radius)
    if unseen:
        raise ValueError(
            f"view {unseen[0]} sees nothing of the model ({len(unseen)} of {len(poses)} "
            "views look away from it, or stand too far to one side)"
        )
    distances = np.linalg.norm(poses[:, :3, 3] - centre, axis=1)
    camera, _ = define_camera(stage, ORBIT_CAMERA, radius, DEFAULT_FOV_DEG, 1.0)
    near = max(float(distances.min()) - 1.5 * radius, 1e-3 * radius)
    camera.GetClippingRangeAttr().Set(Gf.Vec2f(near, float(distances.max()) + 1.5 * radius))
    millimetres = _APERTURE_MM / width  # per pixel
    camera.GetVerticalApertureAttr().Set(height * millimetres)
    lens = (
        camera.GetFocalLengthAttr(),
        camera.CreateHorizontalApertureOffsetAttr(),
        camera.CreateVerticalApertureOffsetAttr(),
    )
    for frame, (f, (cx, cy)) in enumerate(zip(focal, principal, strict=True)):
        code = Usd.TimeCode(frame)
        # USD's offsets are in millimetres from the centre, its vertical one upward.
        values = (f * millimetres, (cx - width / 2) * millimetres, (height / 2 - cy) * millimetres)
        for attribute, value in zip(lens, values, strict=True):
            attribute.Set(float(value), code)
    return author_poses(camera, poses), []


def author_camera_motion(stage: Usd.Stage, orientations: Array) -> tuple[int, list[str]]:
    """The scene camera carried about the origin by the inverse of each frame's turn."""
    fov, to_world = retire_cameras(stage)
    radius = turning_radius(*object_bounds(stage))
    distance = float(np.linalg.norm(to_world[:3, 3]))
    camera, _ = define_camera(stage, ORBIT_CAMERA, radius, fov, distance)
    turns = np.tile(np.eye(4), (len(orientations), 1, 1))
    turns[:, :3, :3] = matrix_from_quaternion(orientations)
    return author_poses(camera, np.swapaxes(turns, 1, 2) @ to_world), []


def jitter_camera(stage: Usd.Stage, distance: Array, focal: Array) -> None:
    """Move ``/World/OrbitCamera`` at each frame along its view to ``distance`` times its
    distance from the model's centre, and scale its focal length by ``focal`` (both shape
    (N,)); its clipping range grows to hold the farthest."""
    camera = UsdGeom.Camera(stage.GetPrimAtPath(ORBIT_CAMERA))
    op = UsdGeom.Xformable(camera).GetOrderedXformOps()[0]
    lens = camera.GetFocalLengthAttr()
    lower, upper = object_bounds(stage)
    centre = (lower + upper) / 2
    far = 0.0
    for frame, (d, f) in enumerate(zip(distance, focal, strict=True)):
        code = Usd.TimeCode(frame)
        pose = np.array(op.Get(code), dtype=np.float64).T  # USD: row vectors
        pose[:3, 3] = centre + float(d) * (pose[:3, 3] - centre)
        op.Set(Gf.Matrix4d(pose.T.tolist()), code)
        lens.Set(float(lens.Get(code)) * float(f), code)
        far = max(far, float(np.linalg.norm(pose[:3, 3] - centre)))
    near, old_far = camera.GetClippingRangeAttr().Get()
    radius = float(np.linalg.norm(upper - centre))
    camera.GetClippingRangeAttr().Set(
        Gf.Vec2f(min(near, 1e-3 * radius), max(old_far, far + 1.5 * radius))
    )
