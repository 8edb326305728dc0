"""COLMAP models read and written: ``cameras``, ``images`` and ``points3D``, as text and as
binary (COLMAP's own layouts, little-endian), for pinhole cameras without distortion."""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..rotation import matrix_from_quaternion
from ..rotation.quaternion import Array
from .cameras import OPENGL_TO_OPENCV, FrameCamera, colmap_pose, focal_length_px
from .views import Views, ViewsError, square_focal

__all__ = ["colmap_binary_views", "colmap_text_views", "write_colmap"]


# COLMAP's camera models by id: name, parameter count, and how to read (f, cx, cy) and the
# distortion (which must be zero) from the parameters; None: not a pinhole, refused.
_COLMAP_MODELS: dict[int, tuple[str, int]] = {
    0: ("SIMPLE_PINHOLE", 3), 1: ("PINHOLE", 4), 2: ("SIMPLE_RADIAL", 4), 3: ("RADIAL", 5),
    4: ("OPENCV", 8), 5: ("OPENCV_FISHEYE", 8), 6: ("FULL_OPENCV", 12), 7: ("FOV", 5),
    8: ("SIMPLE_RADIAL_FISHEYE", 4), 9: ("RADIAL_FISHEYE", 5), 10: ("THIN_PRISM_FISHEYE", 12),
    11: ("RAD_TAN_THIN_PRISM_FISHEYE", 16),
}  # fmt: skip
_PINHOLES = {"SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV"}


@dataclass(frozen=True)
class _ColmapCamera:
    width: int
    height: int
    focal: float
    principal: tuple[float, float]


def _colmap_camera(model: str, width: int, height: int, params: Sequence[float]) -> _ColmapCamera:
    if model not in _PINHOLES:
        raise ViewsError(f"model {model} is not a pinhole: use PINHOLE, SIMPLE_PINHOLE or OPENCV")
    expected = dict(_COLMAP_MODELS.values())[model]
    if len(params) != expected:
        raise ViewsError(f"{model} has {expected} parameters, not {len(params)}")
    if width < 1 or height < 1:
        raise ViewsError(f"size {width}×{height}: give a positive width and height")
    if not all(math.isfinite(p) for p in params):
        raise ViewsError(f"parameters {list(params)} are not all finite")
    if model in ("PINHOLE", "OPENCV"):
        fx, fy, cx, cy, *distortion = params
    else:
        (fx, cx, cy, *distortion), fy = params, params[0]
    if any(distortion):
        raise ViewsError(
            f"{model} with distortion {list(distortion)}: only distortion-free pinholes are "
            "rendered (undistort the images, e.g. colmap image_undistorter)"
        )
    return _ColmapCamera(width, height, square_focal(fx, fy), (cx, cy))


def _colmap_pose(qvec: Sequence[float], tvec: Sequence[float]) -> Array:
    """Camera-to-world in OpenGL axes from COLMAP's world-to-camera (OpenCV axes)."""
    q = np.asarray(qvec, dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if not math.isfinite(norm) or abs(norm - 1.0) > 1e-3:
        raise ViewsError(f"quaternion {q.tolist()} is not a rotation (its norm is {norm:g})")
    if not np.isfinite(tvec).all():
        raise ViewsError("translation not finite")
    rotation = matrix_from_quaternion(q / norm)
    pose = np.eye(4)
    pose[:3, :3] = rotation.T @ OPENGL_TO_OPENCV
    pose[:3, 3] = -rotation.T @ np.asarray(tvec, dtype=np.float64)
    return pose


def _assemble(
    cameras: dict[int, _ColmapCamera], images: list[tuple[int, Array, int, str]], where: str
) -> Views:
    """Views of COLMAP images (id, pose, camera id, name), in the order of their names."""
    if not images:
        raise ViewsError(f"{where}: no images")
    images = sorted(images, key=lambda image: image[3])
    used = []
    for image_id, _, camera_id, _ in images:
        if camera_id not in cameras:
            raise ViewsError(f"{where}: image {image_id} names camera {camera_id}, not defined")
        used.append(cameras[camera_id])
    sizes = {(c.width, c.height) for c in used}
    if len(sizes) > 1:
        listed = ", ".join(f"{w}×{h}" for w, h in sorted(sizes))
        raise ViewsError(f"{where}: images of several sizes ({listed}): one size per job")
    (width, height), = sizes  # fmt: skip
    return Views(
        width,
        height,
        np.stack([pose for _, pose, _, _ in images]),
        np.array([c.focal for c in used]),
        np.array([c.principal for c in used]),
        tuple(name for *_, name in images),
    )


def _lines(text: str) -> list[tuple[int, str]]:
    return [(n, line.strip()) for n, line in enumerate(text.splitlines(), start=1)
            if not line.lstrip().startswith("#")]  # fmt: skip


def _numbers(parts: Sequence[str], kinds: str) -> list[float]:
    try:
        return [int(p) if kind == "i" else float(p) for p, kind in zip(parts, kinds, strict=True)]
    except ValueError:
        raise ViewsError(f"{' '.join(parts)!r} is not numbers") from None


def colmap_text_views(cameras: str, images: str) -> Views:
    """Views from COLMAP's ``cameras.txt`` and ``images.txt``.

    Raises
    ------
    ViewsError
        Naming the file and line.
    """
    models: dict[int, _ColmapCamera] = {}
    for number, line in _lines(cameras):
        if not line:
            continue
        parts = line.split()
        try:
            if len(parts) < 4:
                raise ViewsError("expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]")
            camera_id, width, height = _numbers([parts[0], *parts[2:4]], "iii")
            params = _numbers(parts[4:], "f" * len(parts[4:]))
            models[int(camera_id)] = _colmap_camera(parts[1], int(width), int(height), params)
        except ViewsError as exc:
            raise ViewsError(f"cameras: line {number}: {exc}") from None
    rows = _lines(images)
    found = []
    # An image is two lines: its pose, then its 2D points (empty when it has none).
    for k in range(0, len(rows), 2):
        number, line = rows[k]
        if not line and k + 1 >= len(rows):
            break
        parts = line.split(maxsplit=9)
        if len(parts) < 10:
            raise ViewsError(
                f"images: line {number}: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME"
            )
        try:
            values = _numbers(parts[:9], "ifffffffi")
            pose = _colmap_pose(values[1:5], values[5:8])
        except ViewsError as exc:
            raise ViewsError(f"images: line {number}: {exc}") from None
        found.append((int(values[0]), pose, int(values[8]), parts[9]))
    return _assemble(models, found, "images")


class _Reader:
    """Little-endian fields of a COLMAP binary file, every count checked against its size."""

    def __init__(self, data: bytes, name: str) -> None:
        self.data, self.name, self.at = data, name, 0

    def read(self, layout: str) -> tuple[float | int, ...]:
        size = struct.calcsize("<" + layout)
        if self.at + size > len(self.data):
            raise ViewsError(f"{self.name}: ends at byte {len(self.data)}, inside a record")
        values = struct.unpack_from("<" + layout, self.data, self.at)
        self.at += size
        return values

    def count(self, least: int) -> int:
        """A record count, refused where the bytes left could not hold that many."""
        (count,) = self.read("Q")
        if count * least > len(self.data) - self.at:
            raise ViewsError(f"{self.name}: says {count} records, more than its size holds")
        return int(count)

    def name_string(self) -> str:
        end = self.data.find(b"\0", self.at)
        if end < 0:
            raise ViewsError(f"{self.name}: an image name without its terminating NUL")
        text = self.data[self.at : end].decode("utf-8", errors="replace")
        self.at = end + 1
        return text


def colmap_binary_views(cameras: bytes, images: bytes) -> Views:
    """Views from COLMAP's ``cameras.bin`` and ``images.bin``.

    Raises
    ------
    ViewsError
    """
    reader = _Reader(cameras, "cameras.bin")
    models = {}
    for _ in range(reader.count(24)):
        camera_id, model_id, width, height = reader.read("iiQQ")
        if model_id not in _COLMAP_MODELS:
            raise ViewsError(f"cameras.bin: camera {camera_id}: unknown model id {model_id}")
        name, count = _COLMAP_MODELS[int(model_id)]
        params = reader.read("d" * count)
        try:
            models[int(camera_id)] = _colmap_camera(name, int(width), int(height), params)
        except ViewsError as exc:
            raise ViewsError(f"cameras.bin: camera {camera_id}: {exc}") from None
    reader = _Reader(images, "images.bin")
    found = []
    for _ in range(reader.count(64)):
        image_id, *q, tx, ty, tz, camera_id = reader.read("idddddddi")
        name = reader.name_string()
        points = reader.count(24)
        reader.read(f"{24 * points}x")
        try:
            pose = _colmap_pose(q, (tx, ty, tz))
        except ViewsError as exc:
            raise ViewsError(f"images.bin: image {image_id}: {exc}") from None
        found.append((int(image_id), pose, int(camera_id), name))
    return _assemble(models, found, "images.bin")


def _lens_key(camera: FrameCamera) -> tuple[int, int, float, float, float]:
    cx, cy = camera.principal
    return camera.width, camera.height, focal_length_px(camera), cx, cy


def write_colmap(
    folder: Path,
    cameras: Sequence[FrameCamera],
    names: Sequence[str],
    points: Array,
    colours: NDArray[np.uint8],
) -> list[str]:
    """The views as a COLMAP model: text in ``colmap/``, binary in ``sparse/0/`` (where
    COLMAP and 3D Gaussian Splatting look); one PINHOLE camera per distinct lens, the
    surface points with their ``colours`` (uint8, shape (P, 3)) and empty tracks.

    Returns the files written, relative to ``folder``.
    """
    lenses: dict[tuple[int, int, float, float, float], int] = {}
    camera_of = [lenses.setdefault(_lens_key(c), len(lenses) + 1) for c in cameras]
    poses = [colmap_pose(c.camera_to_world) for c in cameras]
    text, binary = folder / "colmap", folder / "sparse" / "0"
    text.mkdir(parents=True, exist_ok=True)
    binary.mkdir(parents=True, exist_ok=True)

    rows = ["# CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]"]
    packed = [struct.pack("<Q", len(lenses))]
    for (width, height, focal, cx, cy), number in lenses.items():
        rows.append(f"{number} PINHOLE {width} {height} {focal!r} {focal!r} {cx!r} {cy!r}")
        packed.append(struct.pack("<iiQQ4d", number, 1, width, height, focal, focal, cx, cy))
    (text / "cameras.txt").write_text("\n".join(rows) + "\n", encoding="utf-8")
    (binary / "cameras.bin").write_bytes(b"".join(packed))

    rows = ["# IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, then its (empty) POINTS2D"]
    packed = [struct.pack("<Q", len(cameras))]
    for number, ((q, t), camera, name) in enumerate(zip(poses, camera_of, names, strict=True), 1):
        values = " ".join(repr(float(v)) for v in (*q, *t))
        rows += [f"{number} {values} {camera} {name}", ""]
        packed.append(struct.pack("<i7di", number, *q, *t, camera))
        packed.append(name.encode() + b"\0" + struct.pack("<Q", 0))
    (text / "images.txt").write_text("\n".join(rows) + "\n", encoding="utf-8")
    (binary / "images.bin").write_bytes(b"".join(packed))

    rows = ["# POINT3D_ID X Y Z R G B ERROR TRACK[]"]
    packed = [struct.pack("<Q", len(points))]
    coloured = zip(points.tolist(), colours.tolist(), strict=True)
    for number, ((x, y, z), (r, g, b)) in enumerate(coloured, 1):
        rows.append(f"{number} {x!r} {y!r} {z!r} {r} {g} {b} 0")
        packed.append(struct.pack("<Q3d3BdQ", number, x, y, z, r, g, b, 0.0, 0))
    (text / "points3D.txt").write_text("\n".join(rows) + "\n", encoding="utf-8")
    (binary / "points3D.bin").write_bytes(b"".join(packed))
    return [f"{place}/{name}" for place, suffix in (("colmap", "txt"), ("sparse/0", "bin"))
            for name in (f"cameras.{suffix}", f"images.{suffix}", f"points3D.{suffix}")]  # fmt: skip
