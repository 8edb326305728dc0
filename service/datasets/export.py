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


def _write_png(path: Path, pixels: NDArray[np.uint8]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    height, width, channels = pixels.shape
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), oiio.ImageSpec(width, height, channels, oiio.UINT8)):
        raise OSError(f"{path}: {oiio.geterror()}")
    try:
        if not out.write_image(np.ascontiguousarray(pixels)):
            raise OSError(f"{path}: {out.geterror()}")
    finally:
        out.close()


def _images(frame: Path, index: int, folder: Path) -> tuple[str, str]:
    """``images/frame_NNNN.png`` (sRGB, straight alpha over a transparent background) and
    ``masks/frame_NNNN.png`` (the alpha, 8 bits) from a premultiplied linear EXR."""
    pixels = np.asarray(oiio.ImageBuf(str(frame)).get_pixels(oiio.FLOAT), dtype=np.float64)
    rgb, alpha = pixels[..., :3], np.clip(pixels[..., 3:4], 0.0, 1.0)
    straight = np.divide(rgb, alpha, out=np.zeros_like(rgb), where=alpha > 1e-6)
    alpha8 = np.round(alpha * 255).astype(np.uint8)
    image, mask = f"images/frame_{index:04d}.png", f"masks/frame_{index:04d}.png"
    _write_png(folder / image, np.concatenate([_srgb(straight), alpha8], axis=-1))
    _write_png(folder / mask, alpha8)
    return image, mask


def _nerfstudio(cameras: list[FrameCamera], images: list[tuple[str, str]]) -> dict[str, object]:
    first = cameras[0]
    focal = focal_length_px(first)
    return {
        "camera_model": "OPENCV",
        "fl_x": focal,
        "fl_y": focal,
        "cx": first.width / 2,
        "cy": first.height / 2,
        "w": first.width,
        "h": first.height,
        "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
        "ply_file_path": "points3D.ply",
        "frames": [
            {
                "file_path": image,
                "mask_path": mask,
                "transform_matrix": camera.camera_to_world.tolist(),
            }
            for camera, (image, mask) in zip(cameras, images, strict=True)
        ],
    }  # fmt: skip


def _nerf_synthetic(
    cameras: list[FrameCamera], images: list[tuple[str, str]], views: list[int]
) -> dict[str, object]:
    return {
        "camera_angle_x": math.radians(cameras[0].fov_x_deg),
        "frames": [
            {
                "file_path": "./" + images[i][0].removesuffix(".png"),
                "transform_matrix": cameras[i].camera_to_world.tolist(),
            }
            for i in views
        ],
    }


def _colmap(
    folder: Path, cameras: list[FrameCamera], images: list[tuple[str, str]], points: Array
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
    for number, (camera, (image, _)) in enumerate(zip(cameras, images, strict=True), start=1):
        q, t = colmap_pose(camera.camera_to_world)
        values = " ".join(repr(float(v)) for v in (*q, *t))
        lines += [f"{number} {values} 1 {Path(image).name}", ""]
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


def export_dataset(
    frames: Path,
    usd: Path,
    output: Path,
    *,
    formats: Sequence[str] = FORMATS,
    split: Sequence[float] = (0.8, 0.1, 0.1),
    seed: int = 0,
    points: int = 10_000,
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

    Raises
    ------
    ValueError
        An unknown format, a split that does not sum to 1, no frames, or frames in which
        the model turns (a drag's or a turntable's: only an orbit's views are exported).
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
            "cameras do not say where the views are: render an orbit (arcball-render orbit)"
        )
    output.mkdir(parents=True, exist_ok=True)
    images = [_images(p, c.index, output) for p, c in zip(paths, cameras, strict=True)]
    files = [name for pair in images for name in pair]
    surface = surface_points(Usd.Stage.Open(str(usd)), points, seed)
    _ply(output / "points3D.ply", surface)
    files.append("points3D.ply")
    splits = split_views(len(cameras), split, seed)
    if "nerfstudio" in formats:
        (output / "transforms.json").write_text(json.dumps(_nerfstudio(cameras, images), indent=1))
        files.append("transforms.json")
    if "nerf-synthetic" in formats:
        for name, views in splits.items():
            document = _nerf_synthetic(cameras, images, views)
            (output / f"transforms_{name}.json").write_text(json.dumps(document, indent=1))
            files.append(f"transforms_{name}.json")
    if "colmap" in formats:
        files += _colmap(output, cameras, images, surface)
    return DatasetExport(output, files, splits)
