"""A dataset's image files: sRGB and 16-bit PNGs, float EXRs, and straight colour without the
rim that dividing a silhouette's few samples by its coverage leaves."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from numpy.typing import NDArray
from scipy.ndimage import maximum_filter

from ..rotation.quaternion import Array

__all__ = ["OPAQUE", "srgb", "straight_colour", "write_image"]

#: Coverage from which a pixel counts as wholly the surface's: 255 in an 8-bit alpha.
OPAQUE = 1.0 - 0.5 / 255
#: How far (pixels) a silhouette pixel looks for the covered surface it is the edge of.
_EDGE_REACH = 2


def straight_colour(rgb: Array, alpha: Array) -> Array:
    """Premultiplied ``rgb`` (H, W, 3) made straight by ``alpha`` (H, W, 1), with each
    silhouette pixel no lighter than the covered surface next to it.

    A pixel the surface covers in part holds few of its samples, often grazing ones that
    reflect the sky: divided by a small alpha, they make a lighter rim than the surface has,
    which a NeRF learns as a halo. So a partly covered pixel's colour is bounded, channel by
    channel, by the lightest wholly covered pixel within two pixels (where there is one).
    """
    straight = np.divide(rgb, alpha, out=np.zeros_like(rgb), where=alpha > 1e-6)
    opaque = alpha[..., 0] >= OPAQUE
    size = 2 * _EDGE_REACH + 1
    bound = np.stack(
        [maximum_filter(np.where(opaque, straight[..., c], -1.0), size=size) for c in range(3)],
        axis=-1,
    )
    edge = (~opaque)[..., None] & (bound >= 0)
    return np.where(edge, np.minimum(straight, bound), straight)


def srgb(linear: Array) -> NDArray[np.uint8]:
    encoded = np.where(
        linear <= 0.0031308,
        12.92 * linear,
        1.055 * np.power(np.maximum(linear, 0), 1 / 2.4) - 0.055,
    )
    return np.clip(np.round(encoded * 255.0), 0, 255).astype(np.uint8)


def write_image(path: Path, pixels: NDArray[np.generic], names: Sequence[str] = ()) -> None:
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
