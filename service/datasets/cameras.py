"""The cameras of rendered frames, read back from their EXRs, and the conventions of each
dataset format: small pure functions over arrays.

A frame's EXR holds OpenEXR's ``worldToCamera`` (row vectors, camera axes as USD's: +X
right, +Y up, looking down −Z) and ``arcball:fov_x_deg``; pixels are square, and the
principal point is the image centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from ..rotation import quaternion_from_matrix
from ..rotation.quaternion import Array

__all__ = [
    "OPENGL_TO_OPENCV",
    "FrameCamera",
    "colmap_pose",
    "focal_length_px",
    "read_frame_camera",
]

#: Camera axes from OpenGL/Blender's (+Y up, looking down −Z) to OpenCV/COLMAP's (+Y down,
#: looking down +Z): the same camera, its Y and Z flipped.
OPENGL_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class FrameCamera:
    """One rendered view: its image size, horizontal field of view and camera-to-world."""

    index: int
    width: int
    height: int
    fov_x_deg: float
    camera_to_world: Array  # (4, 4), column vectors, OpenGL camera axes
    #: The turning object's orientation ``w x y z`` (the identity in an orbit).
    orientation: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)
    #: The principal point's offset from the image centre, fractions of width and height.
    principal_offset: tuple[float, float] = (0.0, 0.0)

    @property
    def principal(self) -> tuple[float, float]:
        """The principal point in pixels from the top-left corner (``cx``, ``cy``)."""
        x, y = self.principal_offset
        return self.width * (0.5 + x), self.height * (0.5 + y)


def read_frame_camera(path: Path) -> FrameCamera:
    """The camera of a frame EXR written by arcball-render."""
    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise ValueError(f"{path}: {oiio.geterror()}")
    spec = image.spec()
    image.close()
    world_to_camera = spec.getattribute("worldToCamera")
    fov = spec.get_float_attribute("arcball:fov_x_deg", 0.0)
    if world_to_camera is None or not fov:
        raise ValueError(f"{path}: no worldToCamera or arcball:fov_x_deg (not a frame of ours)")
    matrix = np.array(world_to_camera, dtype=np.float64).reshape(4, 4).T  # row → column
    offset = spec.get_string_attribute("arcball:principal_offset", "0 0").split()
    return FrameCamera(
        spec.get_int_attribute("arcball:frame", 0),
        spec.width,
        spec.height,
        fov,
        np.linalg.inv(matrix).astype(np.float64),
        tuple(
            float(c) for c in spec.get_string_attribute("arcball:orientation", "1 0 0 0").split()
        ),
        (float(offset[0]), float(offset[1])),
    )


def focal_length_px(camera: FrameCamera) -> float:
    """The focal length in pixels: half the width over the tangent of half the field of view."""
    return camera.width / 2 / math.tan(math.radians(camera.fov_x_deg) / 2)


def colmap_pose(camera_to_world: Array) -> tuple[Array, Array]:
    """COLMAP's world-to-camera rotation as a quaternion ``(QW, QX, QY, QZ)`` and its
    translation, in OpenCV camera axes.

    Returns
    -------
    quaternion : ndarray, shape (4,)
    translation : ndarray, shape (3,)
    """
    rotation = OPENGL_TO_OPENCV @ camera_to_world[:3, :3].T
    translation = -rotation @ camera_to_world[:3, 3]
    quaternion = quaternion_from_matrix(rotation)
    return quaternion * (1.0 if quaternion[0] >= 0 else -1.0), translation
