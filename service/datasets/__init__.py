"""Rendered views exported as datasets for 3D reconstruction (nerfstudio, NeRF-synthetic, COLMAP
text and binary, 3D Gaussian Splatting's depth), and given cameras read back from those
formats. Above :mod:`service.usd`; it reads rendered files and needs no renderer."""

from .cameras import FrameCamera, colmap_pose, focal_length_px, read_frame_camera
from .colmap import colmap_binary_views, colmap_text_views, write_colmap
from .export import (
    FORMATS,
    SPLITS,
    Alpha,
    DatasetExport,
    Format,
    export_dataset,
    split_views,
)
from .points import surface_points
from .views import Views, ViewsError, rigid_pose

__all__ = [
    "FORMATS",
    "SPLITS",
    "Alpha",
    "DatasetExport",
    "Format",
    "FrameCamera",
    "Views",
    "ViewsError",
    "colmap_binary_views",
    "colmap_pose",
    "colmap_text_views",
    "export_dataset",
    "focal_length_px",
    "read_frame_camera",
    "rigid_pose",
    "split_views",
    "surface_points",
    "write_colmap",
]
