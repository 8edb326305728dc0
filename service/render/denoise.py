"""Denoising on the CPU with Intel Open Image Denoise (the ``pyoidn`` package)."""

from __future__ import annotations

import numpy as np

from ..rotation.quaternion import Array

__all__ = ["denoise"]


def denoise(color: Array, albedo: Array, normal: Array) -> Array:
    """Denoise linear HDR RGB with albedo and normal guides, all shape (H, W, 3).

    Pixels are premultiplied by alpha; uncovered pixels (all zero) stay zero.
    """
    import pyoidn  # here, not above: only denoised frames pay for loading it

    clean = pyoidn.denoise(
        np.ascontiguousarray(np.maximum(color, 0.0), dtype=np.float32),
        albedo=np.ascontiguousarray(np.clip(albedo, 0.0, 1.0), dtype=np.float32),
        normal=np.ascontiguousarray(np.clip(normal, -1.0, 1.0), dtype=np.float32),
        hdr=True,
    )
    return np.asarray(clean, dtype=np.float32)
