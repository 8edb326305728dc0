"""The Mitsuba sensor a USD camera becomes: its pose, lens and film, and the pass that samples
each pixel once at its centre."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..usd.geometry import CameraSetup, Lens
from .options import PIXEL_FILTERS, RenderOptions

__all__ = ["SURFACE_CHANNELS", "principal_point", "sensor", "surface_pass"]


#: What the surface pass reads: Mitsuba's ``depth`` (along the ray, 0 where nothing is hit)
#: tells a hit, and the view-axis depth comes from the position.
SURFACE_CHANNELS = "hit:depth,position:position,normal:sh_normal,shape:shape_index"


def surface_pass(mi: Any, camera: CameraSetup, options: RenderOptions) -> tuple[Any, Any]:
    """The scene's camera again, sampling each pixel once at its centre (a stratified sampler
    without jitter) into a box-filtered film: every pixel holds the surface its centre sees."""
    if not options.surface_aovs:
        return None, None
    centred = sensor(
        mi, camera, options, {"type": "stratified", "jitter": False, "sample_count": 1}
    )
    centred["film"]["rfilter"] = dict(PIXEL_FILTERS["box"])
    return mi.load_dict(centred), mi.load_dict({"type": "aov", "aovs": SURFACE_CHANNELS})


def sensor(
    mi: Any, camera: CameraSetup, options: RenderOptions, sampler: dict[str, Any]
) -> dict[str, Any]:
    """Mitsuba's perspective sensor for the USD camera, its film as asked, and ``sampler``
    (:func:`~service.render.plugins.sampler_dict`'s, or the surface pass's own)."""
    m = camera.to_world
    origin = m[:3, 3]
    forward = m[:3, :3] @ np.array([0.0, 0.0, -1.0])
    up = m[:3, :3] @ np.array([0.0, 1.0, 0.0])
    film: dict[str, Any] = {
        "type": "hdrfilm",
        "width": options.width,
        "height": options.height,
        "pixel_format": "rgba",
    }
    film["rfilter"] = dict(PIXEL_FILTERS[options.reconstruction_filter])
    return {
        "type": "perspective",
        "fov": camera.fov_x_deg,
        "fov_axis": "x",
        **principal_point(camera.lens),
        "near_clip": camera.near,
        "far_clip": camera.far,
        "to_world": mi.ScalarTransform4f().look_at(
            origin=origin.tolist(), target=(origin + forward).tolist(), up=up.tolist()
        ),
        "film": film,
        "sampler": sampler,
    }


def principal_point(lens: Lens) -> dict[str, float]:
    """Mitsuba's principal point offsets for ``lens``: fractions of the film, both signs
    opposite to the lens' (the offset moves the frustum, not the image's point)."""
    x, y = lens.offset
    return {"principal_point_offset_x": -x, "principal_point_offset_y": -y}
