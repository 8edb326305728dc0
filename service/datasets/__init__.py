"""Rendered views exported as datasets for 3D reconstruction: nerfstudio, NeRF-synthetic and
COLMAP text. Above :mod:`service.usd`; it reads rendered files and needs no renderer."""

from .cameras import FrameCamera, colmap_pose, focal_length_px, read_frame_camera
from .export import (
    FORMATS,
    SPLITS,
    DatasetExport,
    Format,
    export_dataset,
    split_views,
    surface_points,
)

__all__ = [
    "FORMATS",
    "SPLITS",
    "DatasetExport",
    "Format",
    "FrameCamera",
    "colmap_pose",
    "export_dataset",
    "focal_length_px",
    "read_frame_camera",
    "split_views",
    "surface_points",
]
