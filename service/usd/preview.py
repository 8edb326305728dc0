"""A low-poly preview of a scene for interactive viewers: triangles, colours and the camera.

The web page draws this while a person drags, so it must frame the model as the render will:
the camera is the one the renderer uses (:func:`~service.usd.geometry.scene_camera`), and the
model turns about the world origin, as the animation's ``/World/Object`` does.
"""

from __future__ import annotations

from dataclasses import dataclass

import fast_simplification
import numpy as np
import OpenImageIO as oiio
from pxr import Usd, UsdGeom, UsdLux, UsdShade
from scipy.spatial import cKDTree

from ..rotation import quaternion_from_matrix
from ..rotation.quaternion import Array
from .geometry import (
    CameraSetup,
    MeshArrays,
    connected_texture,
    gprim_arrays,
    preview_surface,
    primvar,
    scene_camera,
    transform_points,
    usd_matrix,
)
from .scenes import Scene

__all__ = [
    "DEFAULT_PREVIEW_TRIANGLES",
    "PreviewMesh",
    "PreviewPart",
    "key_light_direction",
    "preview_mesh",
]

#: Triangles in a preview unless the caller asks for another budget.
DEFAULT_PREVIEW_TRIANGLES = 4000
_GREY = np.array([0.18, 0.18, 0.18])
#: Triangles of a prim past which it is clustered to four times its budget before it is
#: simplified (:func:`_cluster`): the quadric simplifier stops early on what clustering
#: leaves non-manifold, but from four times the budget it still reaches it.
_CLUSTERED_ABOVE = 200_000


@dataclass(frozen=True)
class PreviewPart:
    """One prim's triangles in world space at rest.

    Attributes
    ----------
    path : str
        The prim it came from.
    moving : bool
        Whether it turns with the model (else it is environment: ground, props).
    points : ndarray, shape (V, 3)
    triangles : ndarray, shape (T, 3)
        Counter-clockwise seen from outside.
    colors : ndarray, shape (V, 3)
        Linear Rec.709 diffuse colour at each vertex.
    """

    path: str
    moving: bool
    points: Array
    triangles: np.ndarray
    colors: Array


@dataclass(frozen=True)
class PreviewMesh:
    """What a viewer needs: the parts, the camera, the key light and how much was simplified away."""

    parts: list[PreviewPart]
    camera: CameraSetup
    source_triangles: int
    light_direction: Array | None = None

    @property
    def triangles(self) -> int:
        return sum(len(part.triangles) for part in self.parts)

    def camera_orientation(self) -> Array:
        """The camera's rotation, camera-to-world ``[w, x, y, z]``: a drag path's ``view_orientation``."""
        rotation = self.camera.to_world[:3, :3]
        return np.asarray(quaternion_from_matrix(rotation / np.linalg.norm(rotation, axis=0)))


def _weld(arrays: MeshArrays, colors: Array) -> tuple[Array, np.ndarray, Array]:
    """Merge vertices that share a position, so the simplifier sees one connected surface."""
    _, first, inverse = np.unique(
        np.round(arrays.points, 7), axis=0, return_index=True, return_inverse=True
    )
    faces = inverse.reshape(-1)[arrays.faces]
    # Welding closes seams but collapses the fans at a UV sphere's poles into slivers, which
    # would leave the simplifier spikes.
    whole = (
        (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
    )
    return arrays.points[first], faces[whole], colors[first]


def _cluster(arrays: MeshArrays, colors: Array, triangles: int) -> tuple[Array, np.ndarray, Array]:
    """Vertex clustering onto a grid fine enough to keep about ``triangles``: each occupied
    cell becomes one vertex (its members' mean position and colour), which welds too.

    A scan of millions of triangles costs the quadric simplifier two seconds a million; the
    grid costs a sort.
    """
    points, faces = arrays.points, arrays.faces.astype(np.int64)
    sample = faces[:: max(1, len(faces) // 100_000)]
    edges = points[sample[:, 1:]] - points[sample[:, :1]]
    area = 0.5 * np.linalg.norm(np.cross(edges[:, 0], edges[:, 1]), axis=1).mean() * len(faces)
    lower = points.min(axis=0)
    extent = float((points.max(axis=0) - lower).max())
    # A closed surface keeps about two triangles per occupied cell.
    cell = max(float(np.sqrt(2.0 * area / triangles)), extent / 2**20, 1e-12)
    grid = np.floor((points - lower) / cell).astype(np.int64)
    _, cluster, members = np.unique(_packed(grid), return_inverse=True, return_counts=True)
    cluster = cluster.reshape(-1)

    def mean(values: Array) -> Array:
        columns = [np.bincount(cluster, weights=values[:, k]) for k in range(values.shape[1])]
        return np.stack(columns, axis=1) / members[:, None]

    merged = cluster[faces]
    whole = (
        (merged[:, 0] != merged[:, 1])
        & (merged[:, 1] != merged[:, 2])
        & (merged[:, 2] != merged[:, 0])
    )
    merged = merged[whole]
    # Two faces between the same three cells are one: keep the first.
    _, first = np.unique(_packed(np.sort(merged, axis=1)), return_index=True)
    return mean(points), merged[np.sort(first)], mean(colors)


def _packed(triples: np.ndarray) -> np.ndarray:
    """Rows of three non-negative integers below 2²¹ as one int64 each, for one ``np.unique``."""
    return (triples[:, 0] << 42) | (triples[:, 1] << 21) | triples[:, 2]


def _texture_colors(texture: UsdShade.Shader, st: Array) -> Array | None:
    asset = texture.GetInput("file").Get() if texture.GetInput("file") else None
    if asset is None or not asset.resolvedPath:
        return None
    pixels = oiio.ImageBuf(asset.resolvedPath).get_pixels(oiio.FLOAT)
    if pixels is None or pixels.ndim != 3:
        return None
    height, width = pixels.shape[:2]
    # st is already flipped to a top-left origin (mesh_arrays does it for Mitsuba).
    col = np.clip((np.mod(st[:, 0], 1.0) * width).astype(int), 0, width - 1)
    row = np.clip((np.mod(st[:, 1], 1.0) * height).astype(int), 0, height - 1)
    rgb = pixels[row, col, :3] if pixels.shape[2] >= 3 else np.repeat(pixels[row, col], 3, 1)
    colorspace = texture.GetInput("sourceColorSpace")
    if colorspace and colorspace.Get() == "raw":
        return np.asarray(rgb, dtype=np.float64)
    linear = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    return np.asarray(linear, dtype=np.float64)


def _vertex_colors(prim: Usd.Prim, arrays: MeshArrays) -> Array:
    """The diffuse colour a preview shows at each vertex: texture, material, displayColor."""
    count = len(arrays.points)
    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    shader = preview_surface(material) if material else None
    if shader is not None:
        diffuse = shader.GetInput("diffuseColor")
        texture = connected_texture(diffuse) if diffuse else None
        if texture is not None and arrays.st is not None:
            colors = _texture_colors(texture, arrays.st)
            if colors is not None:
                return colors
        value = diffuse.Get() if diffuse else None
        if value is not None:
            return np.tile(np.asarray(value, dtype=np.float64), (count, 1))
    display, _ = primvar(prim, "displayColor", Usd.TimeCode.EarliestTime())
    color = _GREY if display is None else display[0]
    return np.tile(np.asarray(color, dtype=np.float64), (count, 1))


def _simplify(
    points: Array, faces: np.ndarray, colors: Array, budget: int
) -> tuple[Array, np.ndarray, Array]:
    simple_points, simple_faces = fast_simplification.simplify(
        points, faces.astype(np.int32), target_count=budget
    )
    # Collapsed vertices move; each keeps the colour of the original vertex nearest to it.
    _, nearest = cKDTree(points).query(simple_points)
    return simple_points, simple_faces, colors[nearest]


def key_light_direction(stage: Usd.Stage, cache: UsdGeom.XformCache) -> Array | None:
    """The unit direction toward the scene's key light, in world space, for one-light shading.

    The first distant light (which shines along its −Z), else the first light with a place
    (seen from the origin, where the model turns); None when there is neither.
    """
    lights = [p for p in stage.Traverse() if p.HasAPI(UsdLux.LightAPI)]
    for prim in sorted(lights, key=lambda p: not p.IsA(UsdLux.DistantLight)):
        world = usd_matrix(cache.GetLocalToWorldTransform(prim))
        if prim.IsA(UsdLux.DistantLight):
            toward = world[:3, :3] @ np.array([0.0, 0.0, 1.0])
        elif prim.IsA(UsdLux.DomeLight):
            continue
        else:
            toward = world[:3, 3]
        norm = float(np.linalg.norm(toward))
        if norm > 0.0:
            return np.asarray(toward / norm)
    return None


def preview_mesh(scene: Scene, max_triangles: int = DEFAULT_PREVIEW_TRIANGLES) -> PreviewMesh:
    """The scene's geometry, simplified to about ``max_triangles``, and its camera.

    Parameters
    ----------
    scene : Scene
    max_triangles : int
        The target, shared among the prims in proportion to their triangles. It is not a
        bound: a prim keeps at least 12 (a box), and the simplifier stops early where any
        further collapse would fold the surface (the gnomon's arrows stop at 108 of 144).

    Returns
    -------
    PreviewMesh
    """
    stage = scene.stage
    code = Usd.TimeCode.EarliestTime()
    cache = UsdGeom.XformCache(code)
    model_path = scene.model().GetPath()
    found: list[tuple[Usd.Prim, MeshArrays]] = []
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if not prim.IsA(UsdGeom.Gprim):
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility(code) == UsdGeom.Tokens.invisible:
            continue
        arrays = gprim_arrays(prim, code)
        if arrays is not None and len(arrays.faces):
            found.append((prim, arrays))
    total = sum(len(arrays.faces) for _, arrays in found)
    parts = []
    for prim, arrays in found:
        world = usd_matrix(cache.GetLocalToWorldTransform(prim))
        placed = MeshArrays(transform_points(world, arrays.points), arrays.faces, st=arrays.st)
        budget = max(12, int(max_triangles * len(placed.faces) / max(total, 1)))
        colors = _vertex_colors(prim, arrays)
        if len(placed.faces) > _CLUSTERED_ABOVE:
            points, faces, colors = _cluster(placed, colors, 4 * budget)
        else:
            points, faces, colors = _weld(placed, colors)
        if len(faces) > budget:
            points, faces, colors = _simplify(points, faces, colors, budget)
        parts.append(
            PreviewPart(
                path=str(prim.GetPath()),
                moving=prim.GetPath().HasPrefix(model_path),
                points=points,
                triangles=np.asarray(faces, dtype=np.int64),
                colors=colors,
            )
        )
    camera = scene_camera(stage, cache, [part.points for part in parts], [])
    return PreviewMesh(
        parts=parts,
        camera=camera,
        source_triangles=total,
        light_direction=key_light_direction(stage, cache),
    )
