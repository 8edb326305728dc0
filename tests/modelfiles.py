"""Model files built at test time with pxr and trimesh, one per upload format.

Every model is the same asymmetric L (two boxes) in a colour of its own, so a render shows
whether it was framed, and whether its base colour came through. ``COLORS`` says which
channel dominates each file's frames.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdUtils, Vt

__all__ = [
    "COLORS",
    "FILES",
    "l_shape",
    "triangle_usda",
    "write_glb",
    "write_obj_zip",
    "write_ply",
    "write_stl",
    "write_sublayer_zip",
    "write_usdz",
    "write_yup_usd_zip",
    "write_zup_cm_usd_zip",
]

# The channel (0 red, 1 green, 2 blue) that dominates a file's colour; None: grey.
COLORS: dict[str, int | None] = {
    "yup.zip": 0,
    "zup-cm.zip": 0,
    "textured.glb": 1,
    "mtl.zip": 2,
    "part.stl": None,
    "colored.ply": 0,
    "sublayer.zip": 2,
    "model.usdz": 1,
}


def l_shape() -> trimesh.Trimesh:
    """An L of two boxes in metres, Y up, about 0.6 m tall, off the origin."""
    upright = trimesh.creation.box(extents=(0.2, 0.6, 0.2))
    upright.apply_translation((0.0, 0.3, 0.0))
    foot = trimesh.creation.box(extents=(0.4, 0.2, 0.2))
    foot.apply_translation((0.2, 0.1, 0.0))
    shape: trimesh.Trimesh = trimesh.util.concatenate([upright, foot])
    shape.apply_translation((0.3, 0.2, -0.1))
    return shape


def _planar_uv(points: np.ndarray) -> np.ndarray:
    low, high = points.min(axis=0), points.max(axis=0)
    return np.asarray((points[:, :2] - low[:2]) / (high[:2] - low[:2]))


def _png(rgb: tuple[int, int, int]) -> bytes:
    """A 16² texture of ``rgb`` with a darker checker, so a texture shows as one."""
    pixels = np.zeros((16, 16, 3), np.uint8)
    pixels[:] = rgb
    pixels[::2, ::2] = (np.array(rgb) * 0.7).astype(np.uint8)
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG")
    return buffer.getvalue()


def _textured_mesh(
    stage: Usd.Stage, path: str, points: np.ndarray, faces: np.ndarray, uv: np.ndarray, texture: str
) -> None:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(faces)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.astype(np.int32).ravel()))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex
    )
    st.Set(Vt.Vec2fArray.FromNumpy(uv.astype(np.float32)))
    material = UsdShade.Material.Define(stage, f"{path}Material")
    shader = UsdShade.Shader.Define(stage, f"{path}Material/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    reader = UsdShade.Shader.Define(stage, f"{path}Material/UV")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    image = UsdShade.Shader.Define(stage, f"{path}Material/Texture")
    image.CreateIdAttr("UsdUVTexture")
    image.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(texture))
    image.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
        reader.ConnectableAPI(), "result"
    )
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        image.ConnectableAPI(), "rgb"
    )
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)


def _zip(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return path


def _stage(path: Path, up: str = UsdGeom.Tokens.y, meters_per_unit: float = 1.0) -> Usd.Stage:
    path.parent.mkdir(parents=True, exist_ok=True)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, up)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    return stage


def _zip_with_red_texture(path: Path, stage: Usd.Stage) -> Path:
    """The stage's saved layer as ``model.usda`` and the texture it names, zipped."""
    stage.GetRootLayer().Save()
    layer = Path(stage.GetRootLayer().realPath).read_bytes()
    return _zip(path, {"model.usda": layer, "tex/red.png": _png((220, 40, 30))})


def write_yup_usd_zip(path: Path) -> Path:
    """The L authored as the project works: Y up, metres, one mesh, a red texture."""
    shape = l_shape()
    stage = _stage(path.parent / f"{path.stem}-src" / "model.usda")
    root = UsdGeom.Xform.Define(stage, "/Model")
    stage.SetDefaultPrim(root.GetPrim())
    _textured_mesh(
        stage, "/Model/L", shape.vertices, shape.faces, _planar_uv(shape.vertices), "./tex/red.png"
    )
    return _zip_with_red_texture(path, stage)


def write_zup_cm_usd_zip(path: Path) -> Path:
    """The same L as a CAD tool writes it: Z up, centimetres, under nested scaled transforms.

    Its points in file units are ``100 × (x, −z, y)`` of the Y-up metres; two nested
    scales of 2 and 5 and a translate put them there.
    """
    shape = l_shape()
    x, y, z = shape.vertices.T
    in_file = 100.0 * np.stack([x, -z, y], axis=1)
    offset = np.array([3.0, -4.0, 1.0])
    local = (in_file - 2.0 * offset) / 10.0
    stage = _stage(path.parent / f"{path.stem}-src" / "model.usda", UsdGeom.Tokens.z, 0.01)
    outer = UsdGeom.Xform.Define(stage, "/Model")
    outer.AddScaleOp().Set(Gf.Vec3f(2.0, 2.0, 2.0))
    stage.SetDefaultPrim(outer.GetPrim())
    inner = UsdGeom.Xform.Define(stage, "/Model/Inner")
    inner.AddTranslateOp().Set(Gf.Vec3d(*offset.tolist()))
    inner.AddScaleOp().Set(Gf.Vec3f(5.0, 5.0, 5.0))
    _textured_mesh(
        stage,
        "/Model/Inner/L",
        local,
        shape.faces,
        _planar_uv(shape.vertices),
        "./tex/red.png",
    )
    return _zip_with_red_texture(path, stage)


def write_glb(path: Path) -> Path:
    """The L as glTF binary with a green base colour texture."""
    shape = l_shape()
    texture = Image.open(io.BytesIO(_png((30, 200, 40))))
    shape.visual = trimesh.visual.TextureVisuals(
        uv=_planar_uv(shape.vertices),
        material=trimesh.visual.material.PBRMaterial(
            baseColorTexture=texture, roughnessFactor=0.6, metallicFactor=0.0
        ),
    )
    path.write_bytes(trimesh.Scene(shape).export(file_type="glb"))
    return path


def write_obj_zip(path: Path) -> Path:
    """The L as OBJ with an MTL giving it a blue diffuse colour, zipped together."""
    shape = l_shape()
    material = trimesh.visual.material.SimpleMaterial(diffuse=(30, 40, 220, 255), name="blue")
    shape.visual = trimesh.visual.TextureVisuals(material=material)
    text, extras = trimesh.exchange.obj.export_obj(
        shape, return_texture=True, mtl_name="l.mtl", include_texture=True
    )
    return _zip(path, {"l.obj": text.encode(), **extras})


def write_stl(path: Path) -> Path:
    path.write_bytes(l_shape().export(file_type="stl"))
    return path


def write_ply(path: Path) -> Path:
    """The L as PLY with red vertex colours."""
    shape = l_shape()
    shape.visual = trimesh.visual.ColorVisuals(
        shape, vertex_colors=np.tile([200, 30, 30, 255], (len(shape.vertices), 1))
    )
    path.write_bytes(shape.export(file_type="ply"))
    return path


def write_sublayer_zip(path: Path) -> Path:
    """A root layer whose geometry (blue) is in a sublayer in a folder of the zip."""
    shape = l_shape()
    folder = path.parent / f"{path.stem}-src"
    (folder / "layers").mkdir(parents=True)
    geometry = Usd.Stage.CreateNew(str(folder / "layers" / "geometry.usda"))
    mesh = UsdGeom.Mesh.Define(geometry, "/Model/L")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(shape.vertices.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(shape.faces)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(shape.faces.astype(np.int32).ravel()))
    mesh.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(0.1, 0.15, 0.8)]))
    geometry.GetRootLayer().Save()
    root = _stage(folder / "root.usda")
    root.GetRootLayer().subLayerPaths.append("./layers/geometry.usda")
    root.SetDefaultPrim(root.GetPrimAtPath("/Model"))
    root.GetRootLayer().Save()
    return _zip(
        path,
        {
            "root.usda": (folder / "root.usda").read_bytes(),
            "layers/geometry.usda": (folder / "layers" / "geometry.usda").read_bytes(),
            "README.txt": b"not part of the model",
        },
    )


def write_usdz(path: Path) -> Path:
    """The L as USDZ with a green texture inside the package."""
    shape = l_shape()
    folder = path.parent / f"{path.stem}-src"
    (folder / "tex").mkdir(parents=True)
    (folder / "tex" / "green.png").write_bytes(_png((30, 200, 40)))
    stage = _stage(folder / "model.usdc")
    root = UsdGeom.Xform.Define(stage, "/Model")
    stage.SetDefaultPrim(root.GetPrim())
    _textured_mesh(
        stage,
        "/Model/L",
        shape.vertices,
        shape.faces,
        _planar_uv(shape.vertices),
        "./tex/green.png",
    )
    stage.GetRootLayer().Save()
    assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(folder / "model.usdc")), str(path))
    return path


#: File name → builder.
FILES = {
    "yup.zip": write_yup_usd_zip,
    "zup-cm.zip": write_zup_cm_usd_zip,
    "textured.glb": write_glb,
    "mtl.zip": write_obj_zip,
    "part.stl": write_stl,
    "colored.ply": write_ply,
    "sublayer.zip": write_sublayer_zip,
    "model.usdz": write_usdz,
}


def triangle_usda(n: int) -> bytes:
    """A one-triangle USDA, a new package for each ``n`` (its third point is at y = 1 + n)."""
    return (
        f'#usda 1.0\n(\n    defaultPrim = "M"\n)\ndef Mesh "M"\n{{\n'
        f"    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, {1 + n}, 0)]\n"
        "    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n}\n"
    ).encode()
