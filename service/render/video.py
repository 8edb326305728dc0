"""Previews people share: an H.264 MP4 of a job's frames, through imageio-ffmpeg's FFmpeg.

imageio-ffmpeg ships a static FFmpeg build (libx264 included) in its wheel, so nothing is
installed on the system. Frames are sent to it one at a time, so memory does not grow with
the animation's length.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..rotation.quaternion import Array

__all__ = ["MAX_VIDEO_SIZE", "video_size", "write_mp4"]

#: Longest side of a preview MP4, in pixels: larger frames are scaled down (by FFmpeg).
MAX_VIDEO_SIZE = 1280


def video_size(width: int, height: int) -> tuple[int, int]:
    """The MP4's size for frames of ``width`` × ``height``: at most :data:`MAX_VIDEO_SIZE` on
    the long side, aspect kept, both even (H.264's 4:2:0 chroma halves each)."""
    scale = min(1.0, MAX_VIDEO_SIZE / max(width, height))
    even = (max(2, 2 * round(width * scale / 2)), max(2, 2 * round(height * scale / 2)))
    return even[0], even[1]


def write_mp4(path: Path, images: Iterable[Array], fps: float) -> None:
    """An H.264 MP4 (yuv420p, ``+faststart`` for playing while it loads) of sRGB frames.

    Parameters
    ----------
    path : Path
        Written under a temporary name, then renamed: never half a file.
    images : iterable of ndarray, shape (H, W, 3), uint8
        The frames, all of one size, read one at a time.
    fps : float
    """
    import imageio_ffmpeg

    frames = iter(images)
    first = next(frames)
    height, width, _ = first.shape
    out_width, out_height = video_size(width, height)
    temporary = path.with_name(f".{path.stem}.{secrets.token_hex(4)}{path.suffix}")
    writer = imageio_ffmpeg.write_frames(
        str(temporary),
        (width, height),
        fps=max(fps, 1.0),
        codec="libx264",
        pix_fmt_out="yuv420p",
        macro_block_size=1,
        quality=None,
        output_params=[
            "-vf",
            f"scale={out_width}:{out_height}:flags=lanczos",
            "-crf",
            "20",
            "-movflags",
            "+faststart",
        ],
    )
    writer.send(None)  # start FFmpeg
    try:
        writer.send(np.ascontiguousarray(first))
        for image in frames:
            writer.send(np.ascontiguousarray(image))
    finally:
        writer.close()
    os.replace(temporary, path)
