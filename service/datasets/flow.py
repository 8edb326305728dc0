"""Optical flow between consecutive frames, exact because the motion is rigid: each pixel's
surface point, lifted by its depth, moved by the model's change of placement (or not, for the
environment) and projected through the next frame's camera; with the pixels it hides.

Flow is in pixels, +x right and +y down, written as Middlebury ``.flo`` (what RAFT, PWC-Net
and most flow tools read). Its mask: 0 where the point is seen in the other frame, 255 where it
is hidden there or leaves the image, 128 where the pixel sees nothing (no flow).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from numpy.typing import NDArray

from ..rotation.quaternion import Array
from .cameras import FrameCamera, focal_length_px, read_frame_camera
from .images import write_image
from .labels import frame_instances

__all__ = ["FLO_TAG", "FlowFrame", "flow", "read_flo", "write_flo", "write_flows"]

#: The ``.flo`` file's first four bytes, as a float: "PIEH".
FLO_TAG = 202021.25
#: A point is seen in the other frame where its depth there is the depth map's within this
#: fraction (and a pixel's width of slope, at grazing surfaces).
_DEPTH_TOLERANCE = 0.01
SEEN, HIDDEN, NOTHING = 0, 255, 128


@dataclass(frozen=True)
class FlowFrame:
    """What flow needs of a rendered frame: its camera, depth, which pixels are the model's,
    and the model's placement."""

    camera: FrameCamera
    depth: Array  # (H, W), 0: nothing seen
    model: NDArray[np.bool_]  # (H, W): the pixel sees the turning model
    object_to_world: Array  # (4, 4)

    @classmethod
    def read(cls, path: Path) -> FlowFrame:
        """From a frame EXR with ``Z`` and ``id`` channels (the depth and instance AOVs)."""
        buffer = oiio.ImageBuf(str(path))
        spec = buffer.spec()
        names = list(spec.channelnames)
        missing = [c for c in ("Z", "id") if c not in names]
        if missing:
            raise ValueError(f"{path}: no {missing[0]} channel: render with --aov depth,instance")
        pixels = np.asarray(buffer.get_pixels(oiio.FLOAT), dtype=np.float64)
        ids = np.rint(pixels[..., names.index("id")]).astype(np.int64)
        named = frame_instances(path, spec)
        turning = [n for n, p in named.items() if p.startswith("/World/Object/")]
        placement = spec.get_string_attribute("arcball:object_to_world", "")
        matrix = (
            np.array([float(c) for c in placement.split()]).reshape(4, 4)
            if placement
            else np.eye(4)
        )
        return cls(
            read_frame_camera(path), pixels[..., names.index("Z")], np.isin(ids, turning), matrix
        )


def _lift(frame: FlowFrame) -> Array:
    """Each pixel centre's surface point in world space, shape (H, W, 3)."""
    camera = frame.camera
    rows, columns = np.indices(frame.depth.shape, dtype=np.float64)
    focal, (cx, cy) = focal_length_px(camera), camera.principal
    local = np.stack(
        [(columns + 0.5 - cx) / focal * frame.depth, -(rows + 0.5 - cy) / focal * frame.depth,
         -frame.depth], axis=-1,
    )  # fmt: skip
    pose = camera.camera_to_world
    return local @ pose[:3, :3].T + pose[:3, 3]


def _project(camera: FrameCamera, points: Array) -> tuple[Array, Array, Array]:
    """Pixel coordinates (u, v, +y down) and depth along the view axis of world ``points``."""
    to_camera = np.linalg.inv(camera.camera_to_world)
    local = points @ to_camera[:3, :3].T + to_camera[:3, 3]
    along = -local[..., 2]
    focal, (cx, cy) = focal_length_px(camera), camera.principal
    with np.errstate(divide="ignore", invalid="ignore"):
        u = cx + focal * local[..., 0] / along
        v = cy - focal * local[..., 1] / along
    return u, v, along


def flow(source: FlowFrame, target: FlowFrame) -> tuple[Array, NDArray[np.uint8]]:
    """The flow from ``source`` to ``target`` and its mask.

    Returns
    -------
    flow : ndarray, shape (H, W, 2)
        Pixels, +x right, +y down; 0 where the pixel sees nothing.
    mask : ndarray of uint8, shape (H, W)
        ``SEEN`` (0), ``HIDDEN`` (255: behind something, or out of the image) or
        ``NOTHING`` (128).
    """
    seen = source.depth > 0
    points = _lift(source)
    motion = target.object_to_world @ np.linalg.inv(source.object_to_world)
    moved = points @ motion[:3, :3].T + motion[:3, 3]
    points = np.where(source.model[..., None], moved, points)
    u, v, along = _project(target.camera, points)
    rows, columns = np.indices(source.depth.shape, dtype=np.float64)
    vectors = np.stack([u - (columns + 0.5), v - (rows + 0.5)], axis=-1)
    height, width = target.depth.shape
    inside = seen & (along > 0) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    x = np.clip(np.nan_to_num(u), 0, width - 1).astype(np.int64)
    y = np.clip(np.nan_to_num(v), 0, height - 1).astype(np.int64)
    there = target.depth[y, x]
    # The depth map there is sampled at a pixel centre, up to half a pixel from the point.
    slack = _DEPTH_TOLERANCE * along + 0.5 * along / focal_length_px(target.camera)
    visible = inside & (there > 0) & (np.abs(there - along) <= slack)
    mask = np.where(seen, np.where(visible, SEEN, HIDDEN), NOTHING).astype(np.uint8)
    return np.where(seen[..., None], vectors, 0.0).astype(np.float32), mask


def write_flo(path: Path, vectors: Array) -> None:
    """Middlebury ``.flo``: the tag, width and height, then (u, v) float32 per pixel."""
    height, width, _ = vectors.shape
    path.parent.mkdir(parents=True, exist_ok=True)
    header = np.array([FLO_TAG], "<f4").tobytes() + np.array([width, height], "<i4").tobytes()
    path.write_bytes(header + np.ascontiguousarray(vectors, "<f4").tobytes())


def read_flo(path: Path) -> Array:
    """A ``.flo`` file's flow, shape (H, W, 2)."""
    data = path.read_bytes()
    if len(data) < 12 or np.frombuffer(data[:4], "<f4")[0] != FLO_TAG:
        raise ValueError(f"{path}: not a .flo file")
    width, height = np.frombuffer(data[4:12], "<i4")
    return np.frombuffer(data[12:], "<f4").reshape(int(height), int(width), 2).copy()


def write_flows(paths: list[Path], output: Path) -> list[str]:
    """Forward and backward flow between each pair of consecutive ``paths`` (frame EXRs), as
    ``flow/forward_NNNN.flo`` (frame N to N + 1), ``flow/backward_NNNN.flo`` (N to N − 1) and
    their masks ``flow/forward_NNNN.png``, ``flow/backward_NNNN.png``; returns the files,
    relative to ``output``."""
    written = []
    # Two frames held at a time, each read once, however many views there are.
    for source, target in itertools.pairwise(FlowFrame.read(p) for p in paths):
        for name, (a, b, index) in {"forward": (source, target, source.camera.index),
                                    "backward": (target, source, target.camera.index)}.items():  # fmt: skip
            vectors, mask = flow(a, b)
            stem = f"flow/{name}_{index:04d}"
            write_flo(output / f"{stem}.flo", vectors)
            write_image(output / f"{stem}.png", mask[..., None])
            written += [f"{stem}.flo", f"{stem}.png"]
    return written
