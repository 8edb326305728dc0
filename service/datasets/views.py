"""Given cameras: the views a job renders exactly, read from a nerfstudio ``transforms.json``,
a COLMAP model (text or binary) or a plain list of camera-to-world matrices.

Every form comes to one :class:`Views`: camera-to-world matrices in OpenGL camera axes (as
nerfstudio's and our own exports write them), and per view a focal length and principal
point in pixels of one image size. Pixels are square and the lens is a distortion-free
pinhole: a camera that says otherwise is refused, not approximated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..rotation.quaternion import Array

__all__ = [
    "RIGID_TOLERANCE",
    "Views",
    "ViewsError",
    "rigid_pose",
    "square_focal",
]

#: How far a pose's rotation may be from orthonormal (max |RᵀR − I|), and its last row from
#: (0, 0, 0, 1): a text file's rounding passes, a scaled or sheared matrix does not.
RIGID_TOLERANCE = 1e-4
#: fx and fy may differ by this fraction (a solver's rounding); more is a non-square pixel.
_SQUARE_TOLERANCE = 1e-3


class ViewsError(ValueError):
    """Cameras that cannot be rendered as given: the message says which and why."""


@dataclass(frozen=True)
class Views:
    """Views of one image size.

    Attributes
    ----------
    width, height : int
    camera_to_world : ndarray, shape (N, 4, 4)
        Column vectors, OpenGL camera axes (+X right, +Y up, looking down −Z).
    focal : ndarray, shape (N,)
        Focal length in pixels.
    principal : ndarray, shape (N, 2)
        Principal point in pixels from the image's top-left corner (``cx``, ``cy``).
    names : tuple of str
        Each view's image name in its source (COLMAP's ``NAME``, nerfstudio's ``file_path``).
    """

    width: int
    height: int
    camera_to_world: Array
    focal: Array
    principal: Array
    names: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.names)

    @property
    def fov_x_deg(self) -> Array:
        """Each view's horizontal field of view, shape (N,)."""
        return np.degrees(2.0 * np.arctan(self.width / (2.0 * self.focal)))

    @property
    def principal_offset(self) -> Array:
        """The principal point's offset from the image centre, as fractions of the width
        and height (+x right, +y down), shape (N, 2)."""
        centre = np.array([self.width, self.height]) / 2.0
        return (self.principal - centre) / np.array([self.width, self.height])

    def scaled(self, width: int, height: int) -> Views:
        """The same views rendered at another size of the same aspect: intrinsics scaled.

        Raises
        ------
        ViewsError
            If the aspect differs by more than a pixel's rounding.
        """
        if (width, height) == (self.width, self.height):
            return self
        if abs(width * self.height - height * self.width) > max(self.width, self.height):
            raise ViewsError(
                f"{width}×{height} is not the cameras' aspect ({self.width}×{self.height}): "
                "render at their size, or at a size of the same shape"
            )
        factor = np.array([width / self.width, height / self.height])
        return replace(
            self,
            width=width,
            height=height,
            focal=self.focal * factor[0],
            principal=self.principal * factor,
        )


def rigid_pose(matrix: Sequence[Sequence[float]]) -> Array:
    """A camera-to-world matrix, checked: 4×4 (or 3×4, its last row implied), finite, a
    rotation (orthonormal, determinant +1) and a translation; shape (4, 4).

    Raises
    ------
    ViewsError
    """
    pose = np.asarray(matrix, dtype=np.float64)
    if pose.shape == (3, 4):
        pose = np.vstack([pose, [0.0, 0.0, 0.0, 1.0]])
    if pose.shape != (4, 4):
        raise ViewsError(f"a {'×'.join(map(str, pose.shape))} matrix: give 4×4 (or 3×4) rows")
    if not np.isfinite(pose).all():
        raise ViewsError("not finite (NaN or infinite values)")
    rotation = pose[:3, :3]
    error = float(np.max(np.abs(rotation.T @ rotation - np.eye(3))))
    if error > RIGID_TOLERANCE or np.linalg.det(rotation) < 0:
        raise ViewsError(
            f"not rigid: its 3×3 part is not a rotation (|RᵀR − I| = {error:.3g}, "
            f"det {np.linalg.det(rotation):.3g}); scaled or mirrored cameras are not rendered"
        )
    if np.max(np.abs(pose[3] - [0.0, 0.0, 0.0, 1.0])) > RIGID_TOLERANCE:
        raise ViewsError(f"not rigid: its last row is {pose[3].tolist()}, not [0, 0, 0, 1]")
    return pose


def square_focal(fx: float, fy: float) -> float:
    """The focal length of square pixels: ``fx`` where ``fy`` agrees.

    Raises
    ------
    ViewsError
    """
    if not (fx > 0 and fy > 0 and math.isfinite(fx) and math.isfinite(fy)):
        raise ViewsError(f"focal length {fx:g}, {fy:g}: give a positive focal length")
    if abs(fx / fy - 1.0) > _SQUARE_TOLERANCE:
        raise ViewsError(
            f"fx {fx:g} and fy {fy:g} differ: pixels that are not square are not rendered"
        )
    return fx
