"""The lecture's two-reflection rotator (after D. Eck's ``simple-rotator.js``).

It keeps the view frame ``(u_x, u_y, u_z)`` in world coordinates and, for each mouse step,
turns the frame by two half-turns: about the half-way vector ``e = (e₁ + e₂)/‖e₁ + e₂‖`` and
then about ``e₁``. Two half-turns about axes at angle ``θ/2`` are a rotation by ``θ`` about
their common normal, here taking ``e₂`` back to ``e₁``: the camera turns against the drag, so
the object appears to follow the cursor exactly as in the ``sphere`` mapping.

This is a reference implementation, one Python step per mouse sample, kept to check the
vectorised arcball against the lecture's construction.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import ArrayLike

from .arcball import ball_coordinates, sphere_points
from .quaternion import Array

__all__ = ["TransvectionRotator", "half_turn"]


def half_turn(axis: ArrayLike, v: ArrayLike) -> Array:
    """Rotate ``v`` by π about the unit ``axis``: ``2(a·v)a − v``, a reflection in the line.

    Parameters
    ----------
    axis : array_like, shape (3,)
    v : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    a = np.asarray(axis, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    return np.asarray(2.0 * np.sum(v * a, axis=-1, keepdims=True) * a - v)


class TransvectionRotator:
    """A view frame turned by mouse drags with two reflections per step.

    Parameters
    ----------
    width, height : float
        Viewport in pixels.
    center : array_like of shape (2,), optional
        Ball centre in pixels; the viewport centre by default.
    radius : float, optional
        Ball radius in pixels; ``min(width, height) / 2`` by default.
    """

    def __init__(
        self,
        width: float,
        height: float,
        center: ArrayLike | None = None,
        radius: float | None = None,
    ) -> None:
        self.center = np.asarray(
            center if center is not None else (width / 2, height / 2), dtype=np.float64
        )
        self.radius = float(radius if radius is not None else min(width, height) / 2)
        self.frame = np.eye(3)  # rows u_x, u_y, u_z in world coordinates
        self.distance: float | None = None

    def set_view(
        self,
        direction: ArrayLike = (0.0, 0.0, 1.0),
        up: ArrayLike = (0.0, 1.0, 0.0),
        distance: float | None = None,
    ) -> None:
        """Look at the origin from ``direction`` (toward the viewer) with ``up`` kept upright."""
        uz = np.asarray(direction, dtype=np.float64)
        uz = uz / np.linalg.norm(uz)
        up_vector = np.asarray(up, dtype=np.float64)
        uy = up_vector - np.dot(up_vector, uz) * uz
        uy /= np.linalg.norm(uy)
        self.frame = np.stack([np.cross(uy, uz), uy, uz])
        self.distance = distance

    def view_matrix(self) -> Array:
        """World-to-view 4×4 matrix, row-major: rows ``u_x, u_y, u_z``, then ``−distance`` in z."""
        m = np.eye(4)
        m[:3, :3] = self.frame
        if self.distance is not None:
            m[2, 3] = -self.distance
        return m

    def ray(self, x: float, y: float) -> Array:
        """The unit ray, in world coordinates, from the ball's centre to the point under (x, y)."""
        view_point = sphere_points(ball_coordinates([x, y], self.center, self.radius))
        return np.asarray(view_point @ self.frame)

    def apply_transvection(self, e1: ArrayLike, e2: ArrayLike) -> None:
        """Turn the frame by the two reflections that carry the drag from ``e1`` to ``e2``."""
        a = np.asarray(e1, dtype=np.float64)
        a = a / np.linalg.norm(a)
        b = np.asarray(e2, dtype=np.float64)
        b = b / np.linalg.norm(b)
        halfway = a + b
        norm = np.linalg.norm(halfway)
        if norm < 1e-12:  # opposite rays: no unique half-way vector, and no mouse step does this
            return
        self.frame = half_turn(a, half_turn(halfway / norm, self.frame))

    def drag(self, xy: ArrayLike) -> None:
        """Apply a whole stroke of screen points, step by step, as mouse-move events would."""
        xy = np.asarray(xy, dtype=np.float64)
        for (x0, y0), (x1, y1) in itertools.pairwise(xy):
            self.apply_transvection(self.ray(x0, y0), self.ray(x1, y1))
