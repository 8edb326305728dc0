"""Rendered views as datasets for NeRF and Gaussian splatting: nerfstudio, NeRF-synthetic
and COLMAP text, from frame EXRs and the USD they were rendered from.

Poses are camera-to-world in the model's own coordinates (metres, +Y up, as its USD file
places it): nothing is recentred or rescaled, so a pose can be checked against the model.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import OpenImageIO as oiio
from numpy.typing import NDArray
from pxr import Usd, UsdGeom

from ..rotation.quaternion import Array
from ..usd.geometry import mesh_arrays, transform_points, usd_matrix
from .cameras import FrameCamera, colmap_pose, focal_length_px, read_frame_camera

__all__ = [
    "DEPTH_UNIT_M",
    "FORMATS",
    "SPLITS",
    "DatasetExport",
    "Format",
    "export_dataset",
    "split_views",
    "surface_points",
]

Format = Literal["nerfstudio", "nerf-synthetic", "colmap"]
FORMATS: tuple[Format, ...] = ("nerfstudio", "nerf-synthetic", "colmap")
SPLITS = ("train", "val", "test")


@dataclass(frozen=True)
class DatasetExport:
    """What :func:`export_dataset` wrote: its files, relative to the output folder."""

    folder: Path
    files: list[str]
    splits: dict[str, list[int]]


def split_views(count: int, fractions: Sequence[float], seed: int) -> dict[str, list[int]]:
    """Disjoint train, val and test views, drawn from ``seed`` in these ``fractions`` (whose
    sum is 1); every view is in one split, and a split of a nonzero fraction has at least one
    when there are views enough."""
    order = np.random.default_rng(seed).permutation(count)
    sizes = [round(f * count) for f in fractions]
    sizes[0] = count - sum(sizes[1:])
    bounds = np.cumsum([0, *sizes])
    return {
        name: sorted(int(i) for i in order[bounds[k] : bounds[k + 1]])
        for k, name in enumerate(SPLITS)
    }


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


def _srgb(linear: Array) -> NDArray[np.uint8]:
    encoded = np.where(
        linear <= 0.0031308,
        12.92 * linear,
        1.055 * np.power(np.maximum(linear, 0), 1 / 2.4) - 0.055,
    )
    return np.clip(np.round(encoded * 255.0), 0, 255).astype(np.uint8)


def _write_image(path: Path, pixels: NDArray[np.generic], names: Sequence[str] = ()) -> None:
    """A PNG of 8 or 16 bits (as ``pixels``' type), or a float EXR with channel ``names``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    height, width, channels = pixels.shape
    kind = {np.dtype(np.uint8): oiio.UINT8, np.dtype(np.uint16): oiio.UINT16}.get(
        pixels.dtype, oiio.FLOAT
    )
    spec = oiio.ImageSpec(width, height, channels, kind)
    if names:
        spec.channelnames = tuple(names)
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec):
        raise OSError(f"{path}: {oiio.geterror()}")
    try:
        if not out.write_image(np.ascontiguousarray(pixels)):
            raise OSError(f"{path}: {out.geterror()}")
    finally:
        out.close()


#: Depth PNGs hold millimetres (``depth_unit_scale_factor`` metres per unit), as nerfstudio
#: reads them; 0 is no depth, as is anything past 65.535 m.
DEPTH_UNIT_M = 0.001


@dataclass(frozen=True)
class _View:
    """One view's files, relative to the dataset's folder."""

    image: str
    mask: str | None
    depth: str | None  # the 16-bit PNG; the EXR beside it has the same name
    normal: str | None


def _channel(pixels: Array, names: list[str], wanted: Sequence[str], frame: Path) -> Array:
    missing = [c for c in wanted if c not in names]
    if missing:
        aov = "depth" if missing[0] == "Z" else "normal"
        raise ValueError(
            f"{frame}: no {missing[0]} channel: render the frames with the {aov} AOV "
            f"(--aov {aov}) to export {aov}s"
        )
    return pixels[..., [names.index(c) for c in wanted]]


def _view(
    frame: Path, camera: FrameCamera, folder: Path, *, masks: bool, depth: bool, normals: bool
) -> _View:
    """A view's files from its premultiplied linear EXR: ``images/frame_NNNN.png`` (sRGB,
    straight alpha over a transparent background), and as asked ``masks/`` (the alpha, 8
    bits), ``depth/`` (EXR in metres and 16-bit PNG in millimetres, along the view axis) and
    ``normals/`` (camera space, OpenGL axes, ``(n + 1) / 2`` in 8 bits; black where the pixel
    sees nothing)."""
    buffer = oiio.ImageBuf(str(frame))
    names = list(buffer.spec().channelnames)
    pixels = np.asarray(buffer.get_pixels(oiio.FLOAT), dtype=np.float64)
    rgb, alpha = pixels[..., :3], np.clip(pixels[..., 3:4], 0.0, 1.0)
    straight = np.divide(rgb, alpha, out=np.zeros_like(rgb), where=alpha > 1e-6)
    alpha8 = np.round(alpha * 255).astype(np.uint8)
    stem = f"frame_{camera.index:04d}"
    view = _View(
        f"images/{stem}.png",
        f"masks/{stem}.png" if masks else None,
        f"depth/{stem}.png" if depth else None,
        f"normals/{stem}.png" if normals else None,
    )
    _write_image(folder / view.image, np.concatenate([_srgb(straight), alpha8], axis=-1))
    if view.mask:
        _write_image(folder / view.mask, alpha8)
    if view.depth:
        metres = _channel(pixels, names, ["Z"], frame)
        _write_image(folder / view.depth.replace(".png", ".exr"), metres.astype(np.float32), ["Z"])
        units = np.round(metres / DEPTH_UNIT_M)
        _write_image(folder / view.depth, np.where(units <= 65535, units, 0).astype(np.uint16))
    if view.normal:
        world = _channel(pixels, names, ["N.X", "N.Y", "N.Z"], frame)
        seen = np.linalg.norm(world, axis=-1, keepdims=True) > 0.5
        camera_space = world @ camera.camera_to_world[:3, :3]  # the rotation's inverse
        encoded = np.round((camera_space + 1.0) * 127.5) * seen
        _write_image(folder / view.normal, np.clip(encoded, 0, 255).astype(np.uint8))
    return view


def _nerfstudio(cameras: list[FrameCamera], views: list[_View]) -> dict[str, object]:
    first = cameras[0]
    focal = focal_length_px(first)
    frames = []
    for camera, view in zip(cameras, views, strict=True):
        frame: dict[str, object] = {
            "file_path": view.image,
            "transform_matrix": camera.camera_to_world.tolist(),
        }
        paths = {"mask_path": view.mask, "depth_file_path": view.depth,
                 "normal_file_path": view.normal}  # fmt: skip
        frames.append(frame | {key: path for key, path in paths.items() if path})
    return {
        "camera_model": "OPENCV",
        "fl_x": focal,
        "fl_y": focal,
        "cx": first.width / 2,
        "cy": first.height / 2,
        "w": first.width,
        "h": first.height,
        "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
        **({"depth_unit_scale_factor": DEPTH_UNIT_M} if views[0].depth else {}),
        "ply_file_path": "points3D.ply",
        "frames": frames,
    }  # fmt: skip


def _nerf_synthetic(
    cameras: list[FrameCamera], views: list[_View], chosen: list[int]
) -> dict[str, object]:
    return {
        "camera_angle_x": math.radians(cameras[0].fov_x_deg),
        "frames": [
            {
                "file_path": "./" + views[i].image.removesuffix(".png"),
                "transform_matrix": cameras[i].camera_to_world.tolist(),
            }
            for i in chosen
        ],
    }


def _colmap(
    folder: Path, cameras: list[FrameCamera], views: list[_View], points: Array
) -> list[str]:
    first = cameras[0]
    focal = focal_length_px(first)
    (folder / "colmap").mkdir(parents=True, exist_ok=True)
    (folder / "colmap" / "cameras.txt").write_text(
        "# CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]\n"
        f"1 PINHOLE {first.width} {first.height} {focal!r} {focal!r} {first.width / 2!r} {first.height / 2!r}\n",
        encoding="utf-8",
    )
    lines = ["# IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, then its (empty) POINTS2D"]
    for number, (camera, view) in enumerate(zip(cameras, views, strict=True), start=1):
        q, t = colmap_pose(camera.camera_to_world)
        values = " ".join(repr(float(v)) for v in (*q, *t))
        lines += [f"{number} {values} 1 {Path(view.image).name}", ""]
    (folder / "colmap" / "images.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
    rows = [
        f"{n} {x!r} {y!r} {z!r} 128 128 128 0"
        for n, (x, y, z) in enumerate(points.tolist(), start=1)
    ]
    (folder / "colmap" / "points3D.txt").write_text(
        "# POINT3D_ID X Y Z R G B ERROR TRACK[]\n" + "\n".join(rows) + "\n", encoding="utf-8"
    )
    return ["colmap/cameras.txt", "colmap/images.txt", "colmap/points3D.txt"]


def _ply(path: Path, points: Array) -> None:
    header = (
        "ply\nformat ascii 1.0\n"
        f"element vertex {len(points)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
    body = "".join(f"{x:.6f} {y:.6f} {z:.6f} 128 128 128\n" for x, y, z in points.tolist())
    path.write_text(header + body, encoding="utf-8")


def _channel_names(frame: Path) -> list[str]:
    image = oiio.ImageInput.open(str(frame))
    if image is None:
        raise ValueError(f"{frame}: {oiio.geterror()}")
    names = list(image.spec().channelnames)
    image.close()
    return names


def export_dataset(
    frames: Path,
    usd: Path,
    output: Path,
    *,
    formats: Sequence[str] = FORMATS,
    split: Sequence[float] = (0.8, 0.1, 0.1),
    seed: int = 0,
    points: int = 10_000,
    masks: bool = True,
    depth: bool | None = None,
    normals: bool | None = None,
) -> DatasetExport:
    """Write the rendered views in ``frames`` (``frame.NNNN.exr``) as a dataset in ``output``.

    Parameters
    ----------
    frames : Path
        The folder of frame EXRs, each with its camera (as arcball-render writes them).
    usd : Path
        The USD they were rendered from: the model's surface points come from it.
    output : Path
    formats : sequence of {"nerfstudio", "nerf-synthetic", "colmap"}
    split : (float, float, float)
        The train, val and test fractions (NeRF-synthetic's files), summing to 1.
    seed : int
        For the split and the surface points.
    points : int
        Surface points for ``points3D.ply`` and COLMAP's ``points3D.txt``.
    masks : bool
        ``masks/``, from the alpha.
    depth, normals : bool, optional
        ``depth/`` and ``normals/``, from the frames' ``Z`` and ``N`` channels (the ``depth``
        and ``normal`` AOVs); None: where the first frame has them.

    Raises
    ------
    ValueError
        An unknown format, a split that does not sum to 1, no frames, depth or normals asked
        of frames without them, or frames in which the model turns (a drag's or a
        turntable's rendered as such: their one camera does not say where each view is).
    """
    unknown = [f for f in formats if f not in FORMATS]
    if unknown:
        raise ValueError(f"unknown dataset format {unknown[0]!r}: use any of {', '.join(FORMATS)}")
    if len(split) != 3 or min(split) < 0 or abs(sum(split) - 1.0) > 1e-9:
        raise ValueError(f"split {tuple(split)}: give train, val and test fractions summing to 1")
    paths = sorted(frames.glob("frame.[0-9][0-9][0-9][0-9].exr"))
    if not paths:
        raise ValueError(f"{frames}: no frame.NNNN.exr to export")
    cameras = [read_frame_camera(p) for p in paths]
    turned = [c.index for c in cameras if abs(abs(c.orientation[0]) - 1.0) > 1e-9]
    if turned:
        raise ValueError(
            f"{frames}: the model turns in these frames (frame {turned[0]} first), so their "
            "one camera does not say where each view is: render an orbit (arcball-render "
            "orbit), or a drag or turntable job with a dataset, which moves the camera instead"
        )
    channels = _channel_names(paths[0])
    depth = "Z" in channels if depth is None else depth
    normals = "N.X" in channels if normals is None else normals
    output.mkdir(parents=True, exist_ok=True)
    views = [
        _view(p, c, output, masks=masks, depth=depth, normals=normals)
        for p, c in zip(paths, cameras, strict=True)
    ]
    files = []
    for view in views:
        files += [name for name in (view.image, view.mask, view.normal) if name]
        if view.depth:
            files += [view.depth, view.depth.replace(".png", ".exr")]
    surface = surface_points(Usd.Stage.Open(str(usd)), points, seed)
    _ply(output / "points3D.ply", surface)
    files.append("points3D.ply")
    splits = split_views(len(cameras), split, seed)
    if "nerfstudio" in formats:
        (output / "transforms.json").write_text(json.dumps(_nerfstudio(cameras, views), indent=1))
        files.append("transforms.json")
    if "nerf-synthetic" in formats:
        for name, chosen in splits.items():
            document = _nerf_synthetic(cameras, views, chosen)
            (output / f"transforms_{name}.json").write_text(json.dumps(document, indent=1))
            files.append(f"transforms_{name}.json")
    if "colmap" in formats:
        files += _colmap(output, cameras, views, surface)
    return DatasetExport(output, files, splits)
