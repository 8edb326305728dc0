"""USD geometry as triangle arrays, transforms as matrices, the camera a stage is seen through,
and the lookups of a surface's shader and texture.

Shared by the renderer and the web page's preview mesh, so both see the same shapes, colours
and camera. Knows nothing of Mitsuba or HTTP.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pxr import Usd, UsdGeom, UsdShade

from ..rotation.quaternion import Array

__all__ = [
    "DEFAULT_FOV_DEG",
    "CameraSetup",
    "Lens",
    "MeshArrays",
    "connected_texture",
    "gprim_arrays",
    "mesh_arrays",
    "preview_surface",
    "primvar",
    "read_lens",
    "scene_camera",
    "transform_normals",
    "transform_points",
    "usd_matrix",
]

#: Horizontal field of view of the camera added to a stage that has none.
DEFAULT_FOV_DEG = 30.0


@dataclass(frozen=True)
class MeshArrays:
    """A triangle mesh: ``points`` (V, 3), ``faces`` (T, 3), optional ``normals`` and ``st``."""

    points: Array
    faces: np.ndarray
    normals: Array | None = None
    st: Array | None = None


@dataclass(frozen=True)
class Lens:
    """A pinhole's horizontal field of view, and its principal point's offset from the image
    centre as fractions of the width and height (+x right, +y down)."""

    fov_x_deg: float
    offset: tuple[float, float] = (0.0, 0.0)


def read_lens(camera: UsdGeom.Camera, code: Usd.TimeCode) -> Lens:
    """The lens of a USD camera at ``code``."""
    gf = camera.GetCamera(code)
    fov = math.degrees(2.0 * math.atan(gf.horizontalAperture / (2.0 * gf.focalLength)))
    offset = (
        gf.horizontalApertureOffset / gf.horizontalAperture,
        -gf.verticalApertureOffset / gf.verticalAperture,  # USD's offset is upward
    )
    return Lens(fov, offset)


@dataclass(frozen=True)
class CameraSetup:
    """The sensor: camera-to-world (column vectors, USD's −Z view), its lens at the first
    time code, and whether the lens changes from frame to frame."""

    prim_path: str | None
    to_world: Array
    lens: Lens
    near: float
    far: float
    lens_moves: bool = False

    @property
    def fov_x_deg(self) -> float:
        return self.lens.fov_x_deg


def usd_matrix(m: Any) -> Array:
    """A USD matrix (row vectors) as a column-vector matrix, shape (4, 4)."""
    return np.array(m).T  # USD row vectors → column vectors


def _expand(
    values: Array, interpolation: str, indices: np.ndarray, face_of_corner: np.ndarray
) -> Array:
    """Per-corner values of a primvar, whatever its interpolation."""
    if interpolation in ("vertex", "varying"):
        return values[indices]
    if interpolation == "faceVarying":
        return values
    if interpolation == "uniform":
        return values[face_of_corner]
    return np.repeat(values[:1], len(indices), axis=0)


def primvar(prim: Usd.Prim, name: str, code: Usd.TimeCode) -> tuple[Array | None, str]:
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if primvar and primvar.HasValue():
        value = primvar.ComputeFlattened(code)
        if value is not None and len(value):
            return np.asarray(value, dtype=np.float64), str(primvar.GetInterpolation())
    return None, ""


def _fan_corners(counts: np.ndarray) -> np.ndarray:
    """Each triangle's three corners (indices into the face-vertex list), shape (T, 3): a
    polygon of n corners fans into n − 2 triangles about its first."""
    if (counts == 3).all():  # a scan's millions of triangles: nothing to fan
        return np.arange(3 * len(counts), dtype=np.int64).reshape(-1, 3)
    starts = np.cumsum(counts) - counts
    per_face = np.maximum(counts - 2, 0)
    face_of_triangle = np.repeat(np.arange(len(counts)), per_face)
    k = np.arange(per_face.sum()) - np.repeat(np.cumsum(per_face) - per_face, per_face)
    first = starts[face_of_triangle]
    return np.stack([first, first + k + 1, first + k + 2], axis=1)


def mesh_arrays(mesh: UsdGeom.Mesh, code: Usd.TimeCode | None = None) -> MeshArrays:
    """Triangulated local-space geometry of a ``UsdGeom.Mesh`` (polygons fanned).

    Vertices are shared when every attribute is per vertex; with face-varying normals or
    texture coordinates each face corner becomes a vertex of its own. Left-handed meshes are
    rewound; ``st`` is flipped to Mitsuba's top-left texture origin.
    """
    code = Usd.TimeCode.EarliestTime() if code is None else code
    points = np.asarray(mesh.GetPointsAttr().Get(code), dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(code), dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(code), dtype=np.int64)
    if len(points) == 0 or len(counts) == 0:
        return MeshArrays(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.uint32))
    corners = _fan_corners(counts)
    if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        corners = corners[:, [0, 2, 1]]
    prim = mesh.GetPrim()
    normals, normal_interp = primvar(prim, "normals", code)
    if normals is None and mesh.GetNormalsAttr().HasValue():
        normals = np.asarray(mesh.GetNormalsAttr().Get(code), dtype=np.float64)
        normal_interp = str(mesh.GetNormalsInterpolation())
    st, st_interp = primvar(prim, "st", code)
    if st is not None:
        st = np.column_stack([st[:, 0], 1.0 - st[:, 1]])
    shared = all(interp in ("vertex", "varying", "") for interp in (normal_interp, st_interp))
    if shared:
        return MeshArrays(points, indices[corners].astype(np.uint32), normals, st)
    face_of_corner = np.repeat(np.arange(len(counts)), counts)
    return MeshArrays(
        points[indices],
        corners.astype(np.uint32),
        None if normals is None else _expand(normals, normal_interp, indices, face_of_corner),
        None if st is None else _expand(st, st_interp, indices, face_of_corner),
    )


def cube_arrays(cube: UsdGeom.Cube) -> MeshArrays:
    h = 0.5 * float(cube.GetSizeAttr().Get())
    points = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    quads = np.array(
        [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    )
    faces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]).astype(np.uint32)
    return MeshArrays(points, faces)


def sphere_arrays(sphere: UsdGeom.Sphere, rows: int = 24, cols: int = 48) -> MeshArrays:
    r = float(sphere.GetRadiusAttr().Get())
    theta, phi = np.meshgrid(
        np.linspace(0, np.pi, rows + 1), np.linspace(0, 2 * np.pi, cols + 1), indexing="ij"
    )
    normals = np.stack(
        [np.sin(theta) * np.sin(phi), np.cos(theta), np.sin(theta) * np.cos(phi)], -1
    ).reshape(-1, 3)
    a = (np.arange(rows)[:, None] * (cols + 1) + np.arange(cols)[None]).ravel()
    faces = np.concatenate(
        [np.stack([a, a + cols + 1, a + cols + 2], 1), np.stack([a, a + cols + 2, a + 1], 1)]
    )
    return MeshArrays(r * normals, faces.astype(np.uint32), normals)


def preview_surface(material: UsdShade.Material) -> UsdShade.Shader | None:
    """The material's surface shader when it is a ``UsdPreviewSurface``, else None."""
    source = material.ComputeSurfaceSource() if material else None
    shader = source[0] if source and source[0] else None
    if shader is None or shader.GetIdAttr().Get() != "UsdPreviewSurface":
        return None
    return shader


def connected_texture(shader_input: UsdShade.Input) -> UsdShade.Shader | None:
    sources, _ = shader_input.GetConnectedSources()
    if not sources:
        return None
    shader = UsdShade.Shader(sources[0].source.GetPrim())
    return shader if shader.GetIdAttr().Get() == "UsdUVTexture" else None


def gprim_arrays(prim: Usd.Prim, code: Usd.TimeCode) -> MeshArrays | None:
    """Local-space triangles of a mesh, cube or sphere; None for other prim types."""
    if prim.IsA(UsdGeom.Mesh):
        return mesh_arrays(UsdGeom.Mesh(prim), code)
    if prim.IsA(UsdGeom.Cube):
        return cube_arrays(UsdGeom.Cube(prim))
    if prim.IsA(UsdGeom.Sphere):
        return sphere_arrays(UsdGeom.Sphere(prim))
    return None


def transform_points(matrix: Array, points: Array) -> Array:
    """``M p`` for points, shape (V, 3)."""
    return np.asarray(points @ matrix[:3, :3].T + matrix[:3, 3])


def transform_normals(matrix: Array, normals: Array) -> Array:
    """Normals by the inverse transpose, renormalised, shape (V, 3)."""
    n = normals @ np.linalg.inv(matrix[:3, :3])
    return np.asarray(n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30))


def scene_camera(
    stage: Usd.Stage, cache: UsdGeom.XformCache, geometry: list[Array], report: list[str]
) -> CameraSetup:
    cameras = sorted(
        (p for p in stage.Traverse() if p.IsA(UsdGeom.Camera)), key=lambda p: str(p.GetPath())
    )
    if cameras:
        prim = cameras[0]
        camera = UsdGeom.Camera(prim)
        gf = camera.GetCamera(Usd.TimeCode.EarliestTime())
        if gf.projection != gf.Perspective:
            report.append(f"{prim.GetPath()}: orthographic projection rendered as perspective")
        near, far = gf.clippingRange.min, gf.clippingRange.max
        if len(cameras) > 1:
            report.append(f"{len(cameras)} cameras: rendering through {prim.GetPath()}")
        lens_attributes = (
            camera.GetFocalLengthAttr(),
            camera.GetHorizontalApertureAttr(),
            camera.GetVerticalApertureAttr(),
            camera.GetHorizontalApertureOffsetAttr(),
            camera.GetVerticalApertureOffsetAttr(),
        )
        return CameraSetup(
            str(prim.GetPath()),
            usd_matrix(cache.GetLocalToWorldTransform(prim)),
            read_lens(camera, Usd.TimeCode.EarliestTime()),
            near,
            far,
            any(a.GetNumTimeSamples() > 1 for a in lens_attributes),
        )
    if not geometry:
        raise ValueError("the stage has no camera and no geometry to frame with one")
    radius = max(float(np.max(np.linalg.norm(points, axis=1))) for points in geometry) or 1.0
    distance = 1.05 * radius / math.sin(math.radians(DEFAULT_FOV_DEG) / 2)
    to_world = np.eye(4)
    to_world[2, 3] = distance
    report.append("no camera: added one on +Z framing all geometry")
    return CameraSetup(
        None,
        to_world,
        Lens(DEFAULT_FOV_DEG),
        max(distance - 1.5 * radius, 1e-3),
        distance + 1.5 * radius,
    )
