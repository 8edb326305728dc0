"""Images priced from their headers, before any pixel is decoded.

A PNG's header says 100 000 × 100 000 in 33 bytes; a reader would allocate 30 GB for it. Each
image of an upload is sized from its header alone (Pillow's lazy open, OpenImageIO for the
formats Pillow does not read) and held to the limits one by one and all together.
"""

from __future__ import annotations

import io
from pathlib import Path

import OpenImageIO as oiio
from PIL import Image

from .limits import AssetError, IngestLimits, over_limit

__all__ = ["IMAGE_SUFFIXES", "header_shape", "price_image", "price_images"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".exr", ".tif", ".tiff", ".hdr", ".tga", ".bmp")


def header_shape(header: bytes) -> tuple[int, int, int]:
    """Width, height and channels of an image held in memory (a glTF's), from its header.

    Raises
    ------
    AssetError
        When no header reads.
    """
    # The size is priced by the caller, against the service's own limit: PIL's bomb check
    # would refuse before saying how large the image claims to be.
    Image.MAX_IMAGE_PIXELS = None
    try:
        with Image.open(io.BytesIO(header)) as image:  # reads the header, decodes nothing
            return image.width, image.height, len(image.getbands())
    except Exception:
        raise AssetError("an embedded image has no header that reads") from None


def price_image(shape: tuple[int, int, int], where: str, limits: IngestLimits) -> int:
    """Refuse an image of ``shape`` past ``max_texture_pixels``; return its values (w × h × c)."""
    width, height, channels = shape
    if width * height > limits.max_texture_pixels:
        raise AssetError(
            f"{where}: {width}×{height} pixels, more than the limit of "
            f"{limits.max_texture_pixels} (max_texture_pixels)",
            413,
        )
    return width * height * channels


def _image_shape(path: Path) -> tuple[int, int, int] | None:
    """Width, height and channels from the image's header, or None when it does not read."""
    Image.MAX_IMAGE_PIXELS = None  # priced here against the service's own limit
    try:
        with Image.open(path) as image:  # reads the header, decodes nothing
            return image.width, image.height, len(image.getbands())
    except Exception:
        pass
    # EXR, HDR and the rest PIL does not know: OpenImageIO reads their headers.
    opened = oiio.ImageInput.open(str(path))
    if opened is None:
        return None
    spec = opened.spec()
    opened.close()
    return spec.width, spec.height * max(spec.depth, 1), spec.nchannels


def price_images(folder: Path, files: list[str], limits: IngestLimits) -> None:
    """Every image among ``files`` priced from its header, one by one and all together.

    Raises
    ------
    AssetError
        An image that does not read; one past ``max_texture_pixels``; images that together
        pass ``max_texture_values`` (width × height × channels, summed).
    """
    total = 0
    for relative in sorted(files):
        if Path(relative).suffix.lower() not in IMAGE_SUFFIXES:
            continue
        shape = _image_shape(folder / relative)
        if shape is None:
            raise AssetError(f"texture {relative}: not a readable image ({oiio.geterror()})")
        total += price_image(shape, f"texture {relative}", limits)
        if total > limits.max_texture_values:
            raise over_limit(
                "textures",
                total,
                "values (width × height × channels, all together)",
                limits.max_texture_values,
                "max_texture_values",
            )
