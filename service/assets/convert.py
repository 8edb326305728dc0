"""Mesh formats (glTF, OBJ, STL, PLY) read by trimesh and written once as a USD layer.

The layer is Y-up and in metres, as glTF is by definition. OBJ, STL and PLY carry no units
or up axis: they are written as they are, and the wrapper layer corrects them when the upload
says what they are (:mod:`service.assets.normalise`). Each material becomes a
``UsdPreviewSurface`` with its base colour (or base colour texture), metallic and roughness.
"""

from __future__ import annotations

import posixpath
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import numpy as np
import trimesh
from PIL import Image
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdShade, Vt

from .limits import AssetError, IngestLimits
from .sandbox import package_path

__all__ = ["mesh_to_usd"]

#: The layer written for a converted mesh, beside the upload's own files.
MODEL_LAYER = "model.usdc"


class _PackageResolver(trimesh.resolvers.Resolver):
    """Files a mesh names (MTL, textures, glTF buffers), from inside the package only."""

    def __init__(self, package: Path, start: str) -> None:
        self.package = package
        self.start = start
        self.refused: list[str] = []
        self.read: set[str] = set()

    def get(self, key: str) -> bytes:
        relative = package_path(self.start, unquote(key.strip()))
        path = None if relative is None else self.package / relative
        if path is None or not path.is_file():
            self.refused.append(key)
            raise FileNotFoundError(key)
        self.read.add(str(relative))
        return path.read_bytes()

    def write(self, name: str, data: Any) -> None:
        raise PermissionError("uploads are read, never written")

    def namespaced(self, namespace: str) -> _PackageResolver:
        return _PackageResolver(self.package, posixpath.join(self.start, namespace))

    def keys(self) -> list[str]:
        return []


def _load(
    package: Path, relative: str, fmt: str, limits: IngestLimits
) -> tuple[trimesh.Scene, set[str]]:
    resolver = _PackageResolver(package, posixpath.dirname(relative))
    # PIL refuses images past twice this many pixels before decoding them (a glTF's own
    # images never pass through the resolver, so the header check cannot see them).
    Image.MAX_IMAGE_PIXELS = limits.max_texture_pixels // 2
    try:
        with (package / relative).open("rb") as file:
            # Unprocessed, so that trimesh keeps what it would quietly repair (NaN points).
            scene = trimesh.load_scene(file, file_type=fmt, resolver=resolver, process=False)
    except Image.DecompressionBombError as exc:
        raise AssetError(f"{relative}: an image is too large ({exc})", 413) from None
    except Exception as exc:  # trimesh raises whatever its parsers raise on a bad file
        _refuse_outside(relative, resolver)
        reason = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise AssetError(f"{relative}: cannot be read as {fmt.upper()} ({reason})") from None
    _refuse_outside(relative, resolver)
    return scene, {relative, *resolver.read}


def _refuse_outside(relative: str, resolver: _PackageResolver) -> None:
    for key in resolver.refused:
        if package_path(resolver.start, unquote(key.strip())) is None:
            raise AssetError(f"{relative}: {key!r} points outside the upload")


def _name(raw: str, taken: set[str], fallback: str) -> str:
    name = Tf.MakeValidIdentifier(raw) if raw else fallback
    unique, n = name, 1
    while unique in taken:
        n += 1
        unique = f"{name}_{n}"
    taken.add(unique)
    return unique


def _rgba(value: Any, default: tuple[float, ...]) -> np.ndarray:
    if value is None:
        return np.asarray(default, dtype=float)
    array = np.asarray(value, dtype=float).ravel()
    if array.max(initial=0.0) > 1.0 or np.asarray(value).dtype.kind in "ui":
        array = array / 255.0
    return np.concatenate([array, [1.0] * (4 - len(array))])[:4]


class _Materials:
    """One ``UsdPreviewSurface`` per trimesh material, textures written as PNG beside it."""

    def __init__(self, stage: Usd.Stage, folder: Path, root: str, warnings: list[str]) -> None:
        self.stage = stage
        self.folder = folder
        self.scope = f"{root}/Materials"
        self.warnings = warnings
        self.made: dict[int, UsdShade.Material] = {}
        self.names: set[str] = set()

    def _texture(self, image: Image.Image, name: str) -> str:
        relative = f"textures/{name}_basecolor.png"
        (self.folder / "textures").mkdir(exist_ok=True)
        image.convert("RGBA" if "A" in image.getbands() else "RGB").save(
            self.folder / relative, format="PNG"
        )
        return relative

    def material(self, pbr: Any) -> UsdShade.Material:
        if id(pbr) in self.made:
            return self.made[id(pbr)]
        name = _name(getattr(pbr, "name", None) or "", self.names, f"Material_{len(self.made)}")
        material = UsdShade.Material.Define(self.stage, f"{self.scope}/{name}")
        shader = UsdShade.Shader.Define(self.stage, f"{self.scope}/{name}/Surface")
        shader.CreateIdAttr("UsdPreviewSurface")
        color = _rgba(getattr(pbr, "baseColorFactor", None), (0.8, 0.8, 0.8, 1.0))
        metallic = getattr(pbr, "metallicFactor", None)
        roughness = getattr(pbr, "roughnessFactor", None)
        shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(
            float(0.0 if metallic is None else metallic)
        )
        shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(
            float(0.5 if roughness is None else roughness)
        )
        diffuse = shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
        image = getattr(pbr, "baseColorTexture", None)
        if isinstance(image, Image.Image):
            reader = UsdShade.Shader.Define(self.stage, f"{self.scope}/{name}/UV")
            reader.CreateIdAttr("UsdPrimvarReader_float2")
            reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
            texture = UsdShade.Shader.Define(self.stage, f"{self.scope}/{name}/BaseColor")
            texture.CreateIdAttr("UsdUVTexture")
            texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(
                Sdf.AssetPath(f"./{self._texture(image, name)}")
            )
            texture.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
            texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
                reader.ConnectableAPI(), "result"
            )
            diffuse.ConnectToSource(texture.ConnectableAPI(), "rgb")
            factor = getattr(pbr, "baseColorFactor", None)
            if factor is not None and not np.allclose(_rgba(factor, ())[:3], 1.0):
                self.warnings.append(
                    f"material {name}: its base colour factor is not applied over its texture"
                )
        else:
            diffuse.Set(Gf.Vec3f(*color[:3].tolist()))
        for attribute, what in (
            ("normalTexture", "normal map"),
            ("metallicRoughnessTexture", "metallic-roughness texture"),
            ("emissiveTexture", "emissive texture"),
            ("occlusionTexture", "occlusion texture"),
        ):
            if getattr(pbr, attribute, None) is not None:
                self.warnings.append(f"material {name}: its {what} is not used")
        material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        self.made[id(pbr)] = material
        return material


def _mesh(stage: Usd.Stage, path: str, geometry: trimesh.Trimesh, materials: _Materials) -> None:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(geometry.vertices.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(
        Vt.IntArray.FromNumpy(np.full(len(geometry.faces), 3, np.int32))
    )
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(geometry.faces.astype(np.int32).ravel()))
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(geometry.vertex_normals.astype(np.float32)))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    low, high = geometry.bounds
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*low.tolist()), Gf.Vec3f(*high.tolist())]))
    visual: Any = geometry.visual
    primvars = UsdGeom.PrimvarsAPI(mesh)
    if visual.kind == "texture" and getattr(visual, "uv", None) is not None:
        st = primvars.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
        st.Set(Vt.Vec2fArray.FromNumpy(np.asarray(visual.uv, dtype=np.float32)))
    material = getattr(visual, "material", None)
    if material is not None:
        pbr = material.to_pbr() if hasattr(material, "to_pbr") else material
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(materials.material(pbr))
    elif visual.kind in ("vertex", "face"):
        colors = np.asarray(visual.vertex_colors, dtype=float)[:, :3] / 255.0
        display = primvars.CreatePrimvar(
            "displayColor", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.constant
        )
        # The renderer shades a displayColor as one colour: its mean stands for the rest.
        display.Set(Vt.Vec3fArray([Gf.Vec3f(*colors.mean(axis=0).tolist())]))
        materials.warnings.append(f"{path}: per-vertex colours are rendered as their mean")


def mesh_to_usd(
    package: Path, relative: str, fmt: str, limits: IngestLimits
) -> tuple[str, set[str], list[str]]:
    """Convert the mesh file ``relative`` in ``package`` to a USD layer written beside it.

    Each node of the file's scene graph becomes a ``Mesh`` under ``/Root`` with its node's
    transform; shared geometry is written once per node that places it.

    Returns
    -------
    layer : str
        The written layer, relative to ``package``.
    sources : set of str
        The files it was made from (the mesh, its MTL, buffers and textures).
    warnings : list of str
        What was dropped or changed.

    Raises
    ------
    AssetError
        A file trimesh cannot read, one that names files outside the package, no faces,
        vertices that are not finite, or more triangles than ``limits.max_triangles``.
    """
    scene, sources = _load(package, relative, fmt, limits)
    placed: list[tuple[str, np.ndarray, trimesh.Trimesh]] = []
    for node in scene.graph.nodes_geometry:
        matrix, geometry_name = scene.graph[node]
        geometry = scene.geometry.get(geometry_name)
        if isinstance(geometry, trimesh.Trimesh) and len(geometry.faces):
            placed.append((node, np.asarray(matrix, dtype=float), geometry))
    if not placed:
        raise AssetError(f"{relative}: no faces in it: nothing to render")
    triangles = sum(len(g.faces) for _, _, g in placed)
    if triangles > limits.max_triangles:
        raise AssetError(
            f"{relative}: {triangles} triangles, more than the limit of {limits.max_triangles}",
            413,
        )
    for node, _, geometry in placed:
        if not np.isfinite(geometry.vertices).all():
            raise AssetError(f"{relative}: mesh {node!r} has vertices that are not finite (NaN)")
    warnings: list[str] = []
    stage = Usd.Stage.CreateNew(str(package / MODEL_LAYER))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Root")
    stage.SetDefaultPrim(root.GetPrim())
    materials = _Materials(stage, package, "/Root", warnings)
    names: set[str] = {"Materials"}
    for node, transform, geometry in placed:
        path = f"/Root/{_name(str(node), names, 'Mesh')}"
        xform = UsdGeom.Xform.Define(stage, path)
        if not np.allclose(transform, np.eye(4)):
            xform.AddTransformOp().Set(Gf.Matrix4d(transform.T.tolist()))
        _mesh(stage, f"{path}/Mesh", geometry, materials)
    stage.GetRootLayer().Save()
    return MODEL_LAYER, sources, warnings
