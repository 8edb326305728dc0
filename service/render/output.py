"""Images out: EXR frames through OpenImageIO, sRGB previews, contact sheet, animated GIF
and MP4."""

from __future__ import annotations

import itertools
import math
import os
import secrets
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import OpenImageIO as oiio

from ..rotation.quaternion import Array
from .video import write_mp4

__all__ = [
    "MAX_SHEET_TILES",
    "THUMBNAIL_SIZE",
    "read_png",
    "sheet_indices",
    "srgb_preview",
    "thumbnail",
    "write_contact_sheet",
    "write_exr",
    "write_gif",
    "write_png",
    "write_previews",
]

#: Longest side of the thumbnails the previews are made of, in pixels.
THUMBNAIL_SIZE = 160
#: Most tiles on a contact sheet; a longer animation's sheet shows evenly spaced frames.
MAX_SHEET_TILES = 64

_BACKDROP = np.array([0.18, 0.18, 0.2])  # linear grey the previews composite over


def _write(path: Path, pixels: Array, spec: oiio.ImageSpec) -> None:
    """Write under a temporary name in the same folder, then rename: never half a file."""
    temporary = path.with_name(f".{path.stem}.{secrets.token_hex(4)}{path.suffix}")
    out = oiio.ImageOutput.create(str(temporary))
    if out is None:
        raise OSError(f"{path}: OpenImageIO cannot write this format ({oiio.geterror()})")
    try:
        if not out.open(str(temporary), spec) or not out.write_image(pixels):
            raise OSError(f"{path}: {out.geterror()}")
    finally:
        out.close()
    os.replace(temporary, path)


def write_exr(
    path: Path,
    pixels: Array,
    channels: Sequence[str],
    metadata: Mapping[str, Any],
    *,
    float32: bool = False,
    float32_channels: Sequence[str] = (),
) -> None:
    """One OpenEXR frame: half float (or 32-bit), zip compressed, alpha, metadata.

    Parameters
    ----------
    path : Path
    pixels : ndarray, shape (H, W, C)
        Linear Rec.709, premultiplied by alpha (channel 3).
    channels : sequence of str, length C
    metadata : mapping
        Attribute name → int, float, str, or a 4×4 array (written as a matrix).
    float32 : bool
    float32_channels : sequence of str
        Channels kept in 32 bits even in a half-float file (depth: half float has 2 mm
        steps at 3 m).
    """
    height, width, count = pixels.shape
    spec = oiio.ImageSpec(width, height, count, oiio.FLOAT if float32 else oiio.HALF)
    spec.channelnames = tuple(channels)
    if float32_channels and not float32:
        spec.channelformats = tuple(
            oiio.TypeDesc(oiio.FLOAT if c in float32_channels else oiio.HALF) for c in channels
        )
    spec.alpha_channel = 3
    spec.attribute("compression", "zip")
    for name, value in metadata.items():
        if isinstance(value, np.ndarray):
            spec.attribute(name, oiio.TypeDesc("matrix"), tuple(float(v) for v in value.ravel()))
        else:
            spec.attribute(name, value)
    _write(path, np.ascontiguousarray(pixels, dtype=np.float32), spec)


def srgb_preview(rgba: Array) -> Array:
    """8-bit sRGB of premultiplied linear RGBA composited over a grey backdrop, shape (H, W, 3)."""
    alpha = np.clip(rgba[..., 3:4], 0.0, 1.0)
    linear = np.clip(rgba[..., :3] + (1.0 - alpha) * _BACKDROP, 0.0, 1.0)
    encoded = np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)
    return np.asarray(np.round(encoded * 255.0), dtype=np.uint8)


def write_png(path: Path, image: Array) -> None:
    """An 8-bit sRGB PNG of an (H, W, 3) uint8 image."""
    height, width, count = image.shape
    _write(path, image, oiio.ImageSpec(width, height, count, oiio.UINT8))


def write_contact_sheet(
    path: Path, images: Sequence[Array], labels: Sequence[str], columns: int = 8
) -> None:
    """Frames side by side in rows, each labelled, as one sRGB PNG."""
    height, width, _ = images[0].shape
    columns = min(columns, len(images))
    rows = math.ceil(len(images) / columns)
    label_height = max(14, height // 8)
    sheet = oiio.ImageBuf(
        oiio.ImageSpec(columns * width, rows * (height + label_height), 3, oiio.UINT8)
    )
    oiio.ImageBufAlgo.fill(sheet, (0.08, 0.08, 0.09))
    for i, (image, label) in enumerate(zip(images, labels, strict=True)):
        x, y = (i % columns) * width, (i // columns) * (height + label_height)
        tile = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, oiio.UINT8))
        tile.set_pixels(oiio.ROI(0, width, 0, height), image)
        oiio.ImageBufAlgo.paste(sheet, x, y + label_height, 0, 0, tile)
        oiio.ImageBufAlgo.render_text(
            sheet,
            x + 3,
            y + label_height - 3,
            label,
            fontsize=label_height - 4,
            textcolor=(0.9, 0.9, 0.9),
        )
    pixels = sheet.get_pixels(oiio.UINT8)
    if pixels is None:
        raise OSError(f"{path}: {sheet.geterror()}")
    write_png(path, pixels)


def write_gif(path: Path, images: Iterable[Array], count: int, fps: float) -> None:
    """An animated GIF of ``count`` sRGB frames, looping, written as they come (one in memory)."""
    frames = iter(images)
    first = next(frames)
    height, width, _ = first.shape
    spec = oiio.ImageSpec(width, height, 3, oiio.UINT8)
    spec.attribute("FramesPerSecond", oiio.TypeDesc("rational"), (max(round(fps), 1), 1))
    spec.attribute("oiio:LoopCount", 0)
    temporary = path.with_name(f".{path.stem}.{secrets.token_hex(4)}{path.suffix}")
    out = oiio.ImageOutput.create(str(temporary))
    if out is None or not out.supports("multiimage"):
        raise OSError(f"{path}: OpenImageIO cannot write animated GIFs here")
    try:
        if not out.open(str(temporary), [spec] * count):
            raise OSError(f"{path}: {out.geterror()}")
        for i, image in enumerate(itertools.chain([first], frames)):
            if i and not out.open(str(temporary), spec, "AppendSubimage"):
                raise OSError(f"{path}: {out.geterror()}")
            if not out.write_image(np.ascontiguousarray(image)):
                raise OSError(f"{path}: {out.geterror()}")
    finally:
        out.close()
    os.replace(temporary, path)


def read_png(path: Path) -> Array:
    """An 8-bit image file as (H, W, 3) uint8."""
    image = oiio.ImageBuf(str(path))
    pixels = image.get_pixels(oiio.UINT8)
    if pixels is None:
        raise OSError(f"{path}: {image.geterror()}")
    return np.asarray(pixels)[..., :3]


def thumbnail(image: Array, size: int = THUMBNAIL_SIZE) -> Array:
    """An (H, W, 3) uint8 image scaled down so that its longest side is at most ``size``."""
    height, width, _ = image.shape
    scale = size / max(height, width)
    if scale >= 1.0:
        return image
    source = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, oiio.UINT8))
    source.set_pixels(oiio.ROI(0, width, 0, height), np.ascontiguousarray(image))
    roi = oiio.ROI(0, max(round(width * scale), 1), 0, max(round(height * scale), 1), 0, 1, 0, 3)
    small = oiio.ImageBufAlgo.resize(source, roi=roi)
    return np.asarray(small.get_pixels(oiio.UINT8))


def sheet_indices(count: int, max_tiles: int = MAX_SHEET_TILES) -> list[int]:
    """Which of ``count`` frames a contact sheet shows: all, or ``max_tiles`` evenly spaced."""
    if count <= max_tiles:
        return list(range(count))
    return sorted({round(i * (count - 1) / (max_tiles - 1)) for i in range(max_tiles)})


def write_previews(
    folder: Path,
    thumbnails: Sequence[Path],
    labels: Sequence[str],
    fps: float,
    video: Iterable[Array] | None = None,
) -> list[Path]:
    """``contact-sheet.png``, ``preview.gif`` and ``preview.mp4``, from frames read one at a
    time.

    Memory stays bounded whatever the length: the sheet holds at most
    :data:`MAX_SHEET_TILES` thumbnails, the GIF and the MP4 are written a frame at a time.

    Parameters
    ----------
    folder : Path
    thumbnails : sequence of Path
        The frames' thumbnails (:data:`THUMBNAIL_SIZE`), for the sheet and the GIF.
    labels : sequence of str
    fps : float
    video : iterable of ndarray, shape (H, W, 3), uint8, optional
        The MP4's frames at their own size (see :func:`~service.render.video.write_mp4`);
        the thumbnails by default.
    """
    shown = sheet_indices(len(thumbnails))
    sheet, gif, mp4 = folder / "contact-sheet.png", folder / "preview.gif", folder / "preview.mp4"
    write_contact_sheet(sheet, [read_png(thumbnails[i]) for i in shown], [labels[i] for i in shown])

    def frames() -> Iterator[Array]:
        for path in thumbnails:
            yield read_png(path)

    write_gif(gif, frames(), len(thumbnails), fps)
    write_mp4(mp4, frames() if video is None else video, fps)
    return [sheet, gif, mp4]
