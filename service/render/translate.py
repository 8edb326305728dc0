"""A composed USD stage → one Mitsuba scene, translated once.

Meshes (and USD cubes and spheres, tessellated) become Mitsuba meshes in world space;
``UsdPreviewSurface`` becomes ``principled``; ``UsdLux`` lights and a ``UsdGeom.Camera``
become emitters and a perspective sensor. Whatever is not supported is skipped and named in
the report. Moving meshes are instances or, where small, keep their local vertices so the
frame loop can move them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pxr import Usd, UsdGeom, UsdLux, UsdShade

from ..rotation.quaternion import Array
from ..usd import animated_prims
from ..usd.geometry import (
    CameraSetup,
    MeshArrays,
    connected_texture,
    gprim_arrays,
    preview_surface,
    primvar,
    scene_camera,
    transform_normals,
    transform_points,
    usd_matrix,
)
from .lights import SUPPORTED_LIGHTS, light_changes, light_dict, light_update, rgb
from .options import RenderOptions
from .plugins import aov_integrator, integrator_dict, sampler_dict
from .sensor import sensor, surface_pass
from .variant import is_scalar

__all__ = [
    "VERTEX_MOVES_PER_SAMPLE",
    "MovingMesh",
    "Translation",
    "translate_stage",
    "translation_report",
]


#: A moving mesh of at most this many triangles per camera sample of a frame moves its
#: vertices, frame by frame, rather than being an instance: building its acceleration
#: structure again costs about 1 µs a triangle, while an instance makes every sample dearer by
#: 3–70 ns, depending on the scene (``benchmarks/bench_moving.py``).
VERTEX_MOVES_PER_SAMPLE = 0.01


@dataclass(frozen=True)
class MovingMesh:
    """A mesh whose world transform changes: its key in the scene, its prim and, where it
    is not an instance (a small mesh, or any in the scalar variant), its local geometry to
    move vertex by vertex."""

    key: str
    prim_path: str
    points: Array | None = None
    normals: Array | None = None


@dataclass
class Translation:
    """What :func:`translate_stage` made: the scene, what moves, the camera and the report."""

    scene: Any
    aov_integrator: Any
    moving: list[MovingMesh]
    camera: CameraSetup
    report: list[str] = field(default_factory=list)
    triangles: int = 0
    #: The camera and integrator of the surface pass
    #: (:func:`~service.render.sensor.surface_pass`); None without surface AOVs.
    surface_sensor: Any = None
    surface_integrator: Any = None
    #: Each mesh's key in the scene → the prim it came from.
    shape_prims: dict[str, str] = field(default_factory=dict)
    #: Each mesh's key → the value of Mitsuba's ``shape_index`` AOV where it is hit.
    shape_indices: dict[str, int] = field(default_factory=dict)
    #: The distant and dome lights that change per frame: key → prim path.
    moving_lights: dict[str, str] = field(default_factory=dict)


class _Materials:
    """``UsdPreviewSurface`` → Mitsuba BSDFs, each material translated once."""

    def __init__(self, mi: Any, report: list[str]) -> None:
        self.mi = mi
        self.report = report
        self.cache: dict[str, Any] = {}

    def _value(self, shader: UsdShade.Shader, name: str, default: Any) -> Any:
        shader_input = shader.GetInput(name)
        if not shader_input:
            return default
        value = shader_input.Get()
        return default if value is None else value

    def _base_color(self, shader: UsdShade.Shader, path: str) -> dict[str, Any]:
        shader_input = shader.GetInput("diffuseColor")
        texture = connected_texture(shader_input) if shader_input else None
        if texture is not None:
            asset = texture.GetInput("file").Get() if texture.GetInput("file") else None
            if asset is not None and asset.resolvedPath:
                wrap = self._value(texture, "wrapS", "repeat")
                colorspace = self._value(texture, "sourceColorSpace", "auto")
                return {
                    "type": "bitmap",
                    "filename": asset.resolvedPath,
                    "raw": colorspace == "raw",
                    "wrap_mode": "clamp"
                    if wrap in ("clamp", "black")
                    else ("mirror" if wrap == "mirror" else "repeat"),
                }
            self.report.append(f"{path}: texture file not found; used its diffuse colour")
        color = self._value(shader, "diffuseColor", (0.18, 0.18, 0.18))
        return {"type": "rgb", "value": [float(c) for c in color]}

    def bsdf(self, prim: Usd.Prim) -> Any:
        material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        key = str(material.GetPath()) if material else f"displayColor:{prim.GetPath()}"
        if key not in self.cache:
            self.cache[key] = self.mi.load_dict(self._describe(prim, material))
        return self.cache[key]

    def _describe(self, prim: Usd.Prim, material: UsdShade.Material | None) -> dict[str, Any]:
        shader = preview_surface(material) if material else None
        if material and shader is None:
            self.report.append(
                f"{material.GetPath()}: only UsdPreviewSurface is translated; used displayColor"
            )
        if shader is None:
            color, _ = primvar(prim, "displayColor", Usd.TimeCode.EarliestTime())
            rgb = [0.18, 0.18, 0.18] if color is None else [float(c) for c in color[0]]
            return {"type": "diffuse", "reflectance": {"type": "rgb", "value": rgb}}
        path = str(material.GetPath()) if material else str(prim.GetPath())
        ior = float(self._value(shader, "ior", 1.5))
        principled = {
            "type": "principled",
            "base_color": self._base_color(shader, path),
            "roughness": float(self._value(shader, "roughness", 0.5)),
            "metallic": float(self._value(shader, "metallic", 0.0)),
            "specular": float(np.clip(((ior - 1) / (ior + 1)) ** 2 / 0.08, 0.0, 1.0)),
        }
        for unsupported in ("emissiveColor", "normal", "displacement", "clearcoat", "occlusion"):
            shader_input = shader.GetInput(unsupported)
            if shader_input and (shader_input.HasConnectedSource() or self._is_set(shader_input)):
                self.report.append(f"{path}: inputs:{unsupported} is not translated")
        opacity = float(self._value(shader, "opacity", 1.0))
        if opacity < 1.0:
            return {
                "type": "mask",
                "opacity": {"type": "rgb", "value": [opacity] * 3},
                "bsdf": principled,
            }
        return principled

    @staticmethod
    def _is_set(shader_input: UsdShade.Input) -> bool:
        value = shader_input.Get()
        if value is None:
            return False
        return bool(np.any(np.asarray(value, dtype=float) != 0.0))


def _shapes(
    mi: Any, key: str, arrays: MeshArrays, bsdf: Any, to_world: Array | None
) -> tuple[dict[str, Any], Any]:
    """The scene's entries for a mesh, and the Mitsuba shape a ray that hits it reports.

    A large moving mesh is an instance of a group holding its local triangles (the scene
    must hold the group too): a frame moves it by its transform, no vertex moves and only the
    scene's top-level acceleration structure is built again (a 5-million-triangle scan's later
    turntable frames took 4.19 s each when its vertices moved, 2.30 s as an instance). A ray
    that hits it reports the mesh inside. Rays through an instance cost more, though, so a
    small one moves its vertices instead (:data:`VERTEX_MOVES_PER_SAMPLE`).
    """
    if to_world is None:
        mesh = _make_mesh(mi, key, arrays, bsdf)
        return {key: mesh}, mesh
    mesh = _make_mesh(mi, f"{key}_local", arrays, bsdf)
    group = mi.load_dict({"type": "shapegroup", "mesh": mesh})
    instance = {
        "type": "instance",
        "shapegroup": group,
        "to_world": mi.ScalarTransform4f(to_world.tolist()),
    }
    return {f"{key}_group": group, key: instance}, mesh


def _shape_indices(mi: Any, scene: Any, hit: dict[str, Any]) -> dict[str, int]:
    """Each mesh's key → the value Mitsuba's ``shape_index`` AOV takes where it is hit: in
    the vectorised variants the registry index of the shape hit (``hit``), in the scalar one
    the place of the scene's shape in its list, from 1."""
    if is_scalar(mi):
        return {shape.id(): number for number, shape in enumerate(scene.shapes(), start=1)}
    import drjit

    dr: Any = drjit  # its stubs cannot follow the variant's types
    return {
        key: int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0])
        for key, shape in hit.items()
    }


def _make_mesh(mi: Any, key: str, arrays: MeshArrays, bsdf: Any) -> Any:
    props = mi.Properties()
    props["bsdf"] = bsdf
    mesh = mi.Mesh(
        key,
        len(arrays.points),
        len(arrays.faces),
        props=props,
        has_vertex_normals=arrays.normals is not None,
        has_vertex_texcoords=arrays.st is not None,
    )
    params = mi.traverse(mesh)
    float_type, index_type = type(params["vertex_positions"]), type(params["faces"])
    params["vertex_positions"] = float_type(np.ravel(arrays.points).astype(np.float32))
    params["faces"] = index_type(np.ravel(arrays.faces).astype(np.uint32))
    if arrays.normals is not None:
        params["vertex_normals"] = float_type(np.ravel(arrays.normals).astype(np.float32))
    if arrays.st is not None:
        params["vertex_texcoords"] = float_type(np.ravel(arrays.st).astype(np.float32))
    params.update()
    return mesh


@dataclass
class _Contents:
    """What a stage holds for the renderer, read before any Mitsuba shape is made."""

    #: Each mesh's key → its triangles, its BSDF and, for a moving mesh, its local-to-world
    #: matrix (its triangles are then local; the others' are in world space).
    meshes: dict[str, tuple[MeshArrays, Any, Array | None]]
    shape_prims: dict[str, str]
    moving: list[MovingMesh]
    lights: dict[str, Any]
    moving_lights: dict[str, str]
    camera: CameraSetup
    report: list[str]
    triangles: int


def _instanced(mi: Any, triangles: int, samples: int) -> bool:
    """Whether a moving mesh of ``triangles`` becomes an instance, for frames of ``samples``
    camera samples; if not, a frame moves its vertices and builds the acceleration structure
    again (see :func:`_shapes`)."""
    # Mitsuba's scalar variant crashes tracing an instance with hidden emitters (3.9.1).
    return not is_scalar(mi) and triangles > samples * VERTEX_MOVES_PER_SAMPLE


def _read(mi: Any, stage: Usd.Stage, time_code: float | None, samples: int) -> _Contents:
    report: list[str] = []
    start = Usd.TimeCode(stage.GetStartTimeCode() if time_code is None else time_code)
    cache = UsdGeom.XformCache(start)
    moving_paths = {str(p.GetPath()) for p in animated_prims(stage)}
    materials = _Materials(mi, report)
    meshes: dict[str, tuple[MeshArrays, Any, Array | None]] = {}
    world_geometry: list[Array] = []
    shape_prims: dict[str, str] = {}
    moving: list[MovingMesh] = []
    lights: dict[str, Any] = {}
    moving_lights: dict[str, str] = {}
    triangles = 0
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        imageable = UsdGeom.Imageable(prim)
        if imageable and imageable.ComputeVisibility(start) == UsdGeom.Tokens.invisible:
            continue
        if prim.HasAPI(UsdLux.LightAPI):
            if not any(prim.IsA(kind) for kind in SUPPORTED_LIGHTS):
                report.append(f"{prim.GetPath()}: {prim.GetTypeName()} is not translated")
                continue
            world = usd_matrix(cache.GetLocalToWorldTransform(prim))
            light = light_dict(mi, prim, world, report, start)
            if light is None:
                continue
            key = f"light_{len(lights):03d}"
            lights[key] = light
            if light_changes(prim, moving_paths):
                if light_update(mi, prim, world, start):
                    moving_lights[key] = str(prim.GetPath())
                else:
                    report.append(f"{prim.GetPath()}: this light is rendered as it starts")
            continue
        if not prim.IsA(UsdGeom.Gprim):
            continue
        arrays = gprim_arrays(prim, start)
        if arrays is None:
            report.append(f"{prim.GetPath()}: {prim.GetTypeName()} is not translated")
            continue
        if len(arrays.faces) == 0:
            continue
        key = f"shape_{len(meshes):03d}"
        world = usd_matrix(cache.GetLocalToWorldTransform(prim))
        world_geometry.append(transform_points(world, arrays.points))
        moves = str(prim.GetPath()) in moving_paths
        if moves and _instanced(mi, len(arrays.faces), samples):
            meshes[key] = (arrays, materials.bsdf(prim), world)
            moving.append(MovingMesh(key, str(prim.GetPath())))
        else:
            normals = None if arrays.normals is None else transform_normals(world, arrays.normals)
            placed = MeshArrays(world_geometry[-1], arrays.faces, normals, arrays.st)
            meshes[key] = (placed, materials.bsdf(prim), None)
            if moves:
                moving.append(MovingMesh(key, str(prim.GetPath()), arrays.points, arrays.normals))
        shape_prims[key] = str(prim.GetPath())
        triangles += len(arrays.faces)
    camera = scene_camera(stage, cache, world_geometry, report)
    if not lights:
        lights["light_default"] = {"type": "constant", "radiance": rgb(np.full(3, 0.5))}
        report.append("no lights: added a uniform grey sky")
    return _Contents(meshes, shape_prims, moving, lights, moving_lights, camera, report, triangles)


def translate_stage(
    stage: Usd.Stage, options: RenderOptions, time_code: float | None = None
) -> Translation:
    """Translate a composed stage, as it is at ``time_code`` (its start by default), into Mitsuba.

    Must run after :func:`~service.render.variant.select_variant`.

    Raises
    ------
    ValueError
        If the stage has neither a camera nor geometry to frame with one.
    """
    import mitsuba as mi

    contents = _read(mi, stage, time_code, options.width * options.height * options.samples)
    shapes: dict[str, Any] = {}
    hit: dict[str, Any] = {}
    for key, mesh in contents.meshes.items():
        entries, hit[key] = _shapes(mi, key, *mesh)
        shapes.update(entries)
    contents.meshes.clear()  # Mitsuba holds its own copies
    report = contents.report
    scene = mi.load_dict(
        {
            "type": "scene",
            "integrator": integrator_dict(mi, options, report),
            "sensor": sensor(mi, contents.camera, options, sampler_dict(mi, options, report)),
            **shapes,
            **contents.lights,
        }
    )
    surface_sensor, surface_integrator = surface_pass(mi, contents.camera, options)
    return Translation(
        scene=scene,
        aov_integrator=aov_integrator(mi, options),
        moving=contents.moving,
        camera=contents.camera,
        report=report,
        triangles=contents.triangles,
        surface_sensor=surface_sensor,
        surface_integrator=surface_integrator,
        shape_prims=contents.shape_prims,
        shape_indices=_shape_indices(mi, scene, hit),
        moving_lights=contents.moving_lights,
    )


def translation_report(stage: Usd.Stage) -> list[str]:
    """What the renderer skips or changes in ``stage``, read as a translation reads it but
    without building the scene (a model of millions of triangles would spend seconds on an
    acceleration structure no one traces).

    Uses the process's Mitsuba variant, or ``scalar_rgb`` (which needs no LLVM) when none is
    set yet.
    """
    import mitsuba as mi

    if mi.variant() is None:
        mi.set_variant("scalar_rgb")
    return _read(mi, stage, None, 0).report
