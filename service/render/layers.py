"""A frame's layers: the RGB denoised, the AOVs Mitsuba rendered, and the surface each
pixel's centre sees (depth, normals, positions), put together in the EXR's channel order."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..rotation.quaternion import Array
from .denoise import denoise
from .options import RENDERED_AOVS, SURFACE_AOVS, RenderOptions

__all__ = ["Image", "Surfaces", "denoised_rgb", "exr_pixels", "rendered_aov"]

Image = NDArray[Any]  # (H, W, C) float32 pixels


@dataclass(frozen=True)
class Surfaces:
    """The surface each pixel's centre sees, in world space; zeros where it sees none."""

    hit: NDArray[np.bool_]  # (H, W)
    position: Image  # (H, W, 3)
    normal: Image  # (H, W, 3), unit shading normals
    instance: Image  # (H, W, 1), the mesh's id, 0: none
    object: Image  # (H, W, 3), the point in the model's normalised box, 0: not the model

    def depth(self, camera_to_world: Array) -> Image:
        """Distance along the view axis, (H, W); 0 where nothing is seen."""
        world_to_camera = np.linalg.inv(camera_to_world)
        camera_z = self.position @ world_to_camera[2, :3] + world_to_camera[2, 3]
        return np.where(self.hit, -camera_z, 0.0).astype(np.float32)


def denoised_rgb(pixels: Image, options: RenderOptions) -> Image:
    """The RGB of ``pixels`` denoised by OIDN, guided by the albedo and normals rendered
    with them (``options.denoise`` has them rendered)."""
    albedo, normal = (rendered_aov(pixels, options, a) for a in ("albedo", "normal"))
    return denoise(pixels[..., :3], albedo, normal)


def rendered_aov(pixels: Image, options: RenderOptions, name: str) -> Image:
    """One of the AOVs Mitsuba rendered (after RGBA, in ``options.render_aovs`` order)."""
    start = 4
    for aov in options.render_aovs:
        width = RENDERED_AOVS[aov][1]
        if aov == name:
            return pixels[..., start : start + width]
        start += width
    raise KeyError(name)


def exr_pixels(
    pixels: Image, options: RenderOptions, surfaces: Surfaces | None, camera_to_world: Array
) -> Image:
    """RGBA and the asked-for AOVs, in ``options.channel_names()`` order.

    RGBA and the albedo are filtered and premultiplied by alpha, as Mitsuba renders them;
    depth, normals, positions, ids and object coordinates are the surface's at each pixel's
    centre (:class:`Surfaces`).
    """
    layers = [pixels[..., :4]]
    for aov in options.aovs:
        if aov == "depth":
            assert surfaces is not None
            layers.append(surfaces.depth(camera_to_world)[..., None])
        elif aov in SURFACE_AOVS:
            assert surfaces is not None
            layers.append(getattr(surfaces, aov))
        else:
            layers.append(rendered_aov(pixels, options, aov))
    return np.concatenate(layers, axis=-1)
