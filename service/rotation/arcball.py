"""The arcball (Shoemake, 1992) and its relatives, vectorised over the samples of a stroke.

Screen points become ball coordinates ``((x − cx)/R, (cy − y)/R)``, are lifted onto the unit
sphere by a *mapping*, optionally constrained to the great circle perpendicular to an axis,
and turned into the rotation of the drag in view space (``x`` right, ``y`` up, ``z`` toward
the viewer).

Mappings
--------
``shoemake``
    Points outside the circle go to the rim; the drag from ``p₀`` to ``p`` is the quaternion
    ``(p₀·p, p₀ × p)``: twice the arc, and independent of the path taken.
``sphere``
    The lecture's angle-axis slide on the same sphere: ``θ = acos(p₁·p₂)`` about ``p₁ × p₂``
    between consecutive samples, once the arc, so the grabbed point stays under the cursor
    (and a closed mouse loop leaves the object turned).
``bell``
    Bell's trackball: the sphere inside ``r = 1/√2``, the hyperbolic sheet ``z = 1/(2r)``
    outside; incremental, once the arc.
``holroyd``
    Bell's sheet projected back onto the sphere, then Shoemake's twice-the-arc quaternion.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from .quaternion import (
    IDENTITY,
    Array,
    matrix_from_quaternion,
    quaternion_from_vectors,
    quaternion_multiply,
    quaternion_normalize,
    unit_vector,
)

__all__ = [
    "CONSTRAINT_NAMES",
    "MODES",
    "Constraint",
    "Mode",
    "ball_coordinates",
    "bell_points",
    "constrain_to_axis",
    "constraint_axis",
    "cumulative_product",
    "drag_rotation",
    "lift_to_ball",
    "nearest_axis",
    "sphere_points",
    "stroke_rotation",
]

Mode = Literal["shoemake", "sphere", "bell", "holroyd"]
MODES: tuple[Mode, ...] = ("shoemake", "sphere", "bell", "holroyd")
_TWICE_THE_ARC = frozenset({"shoemake", "holroyd"})

CONSTRAINT_NAMES: tuple[str, ...] = (
    "view-x",
    "view-y",
    "view-z",
    "body-x",
    "body-y",
    "body-z",
    "nearest-view",
    "nearest-body",
)
#: ``None``, an axis in view space, or one of :data:`CONSTRAINT_NAMES`.
Constraint = None | str | ArrayLike


def ball_coordinates(xy: ArrayLike, center: ArrayLike, radius: float) -> Array:
    """Screen pixels (``y`` down) to ball coordinates (``y`` up, unit radius).

    Parameters
    ----------
    xy : array_like, shape (N, 2)
    center : array_like, shape (2,)
    radius : float

    Returns
    -------
    ndarray, shape (N, 2)
    """
    xy = np.asarray(xy, dtype=np.float64)
    cx, cy = np.asarray(center, dtype=np.float64)
    return np.stack([(xy[..., 0] - cx) / radius, (cy - xy[..., 1]) / radius], axis=-1)


def sphere_points(p: ArrayLike) -> Array:
    """Lift ball coordinates onto the unit sphere, outside points onto the rim (``z = 0``).

    Parameters
    ----------
    p : array_like, shape (..., 2)

    Returns
    -------
    ndarray, shape (..., 3)
        Unit vectors with ``z ≥ 0``.
    """
    p = np.asarray(p, dtype=np.float64)
    r2 = np.sum(p * p, axis=-1)
    outside = r2 > 1.0
    scale = np.where(outside, 1.0 / np.sqrt(np.where(outside, r2, 1.0)), 1.0)
    z = np.sqrt(np.clip(1.0 - r2, 0.0, None))
    return np.concatenate([p * scale[..., None], z[..., None]], axis=-1)


def bell_points(p: ArrayLike) -> Array:
    """Lift ball coordinates onto Bell's surface: sphere inside ``r² ≤ ½``, ``z = 1/(2r)`` outside.

    Parameters
    ----------
    p : array_like, shape (..., 2)

    Returns
    -------
    ndarray, shape (..., 3)
        Not unit length outside ``r = 1/√2``.
    """
    p = np.asarray(p, dtype=np.float64)
    r2 = np.sum(p * p, axis=-1)
    on_sheet = r2 > 0.5
    z = np.where(
        on_sheet, 0.5 / np.sqrt(np.where(on_sheet, r2, 1.0)), np.sqrt(np.clip(1.0 - r2, 0.0, None))
    )
    return np.concatenate([p, z[..., None]], axis=-1)


def lift_to_ball(p: ArrayLike, mode: Mode) -> Array:
    """Unit points on the ball for ``mode``: the sphere, or Bell's sheet normalised.

    Parameters
    ----------
    p : array_like, shape (..., 2)
        Ball coordinates.
    mode : {"shoemake", "sphere", "bell", "holroyd"}

    Returns
    -------
    ndarray, shape (..., 3)
    """
    if mode in ("shoemake", "sphere"):
        return sphere_points(p)
    if mode in ("bell", "holroyd"):
        points = bell_points(p)
        return np.asarray(points / np.linalg.norm(points, axis=-1, keepdims=True))
    raise ValueError(f"unknown mode {mode!r}: use one of {', '.join(MODES)}")


def constrain_to_axis(points: ArrayLike, axis: ArrayLike) -> Array:
    """Project points onto the great circle perpendicular to a unit axis (Shoemake).

    The projection is taken on the front hemisphere (``z ≥ 0``). A point on the axis itself
    has no projection; it goes to a fixed point of the circle (``[1, 0, 0]`` for an axis along
    ``z``, else the circle's point in the screen plane), so every input has a defined result.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        Unit vectors.
    axis : array_like, shape (3,)
        Unit vector.

    Returns
    -------
    ndarray, shape (..., 3)
        Unit vectors perpendicular to ``axis``.
    """
    points = np.asarray(points, dtype=np.float64)
    a = np.asarray(axis, dtype=np.float64)
    on_plane = points - np.sum(points * a, axis=-1, keepdims=True) * a
    on_plane = np.where(on_plane[..., 2:3] < 0.0, -on_plane, on_plane)
    norm = np.linalg.norm(on_plane, axis=-1, keepdims=True)
    in_screen = np.array([-a[1], a[0], 0.0])
    in_screen_norm = np.linalg.norm(in_screen)
    fallback = in_screen / in_screen_norm if in_screen_norm > 1e-12 else np.array([1.0, 0.0, 0.0])
    degenerate = norm < 1e-12
    return np.where(degenerate, fallback, on_plane / np.where(degenerate, 1.0, norm))


def nearest_axis(point: ArrayLike, axes: ArrayLike) -> int:
    """Index of the axis whose constraint circle passes nearest ``point`` (Shoemake).

    Parameters
    ----------
    point : array_like, shape (3,)
        Unit vector on the ball.
    axes : array_like, shape (K, 3)
        Unit axes; ties go to the first.

    Returns
    -------
    int
    """
    point = np.asarray(point, dtype=np.float64)
    axes = np.asarray(axes, dtype=np.float64)
    projected = np.stack([constrain_to_axis(point, a) for a in axes])
    return int(np.argmax(projected @ point))


def constraint_axis(
    constraint: Constraint, press_point: ArrayLike, body_orientation: ArrayLike
) -> Array | None:
    """Resolve a stroke's constraint to one unit axis in view space, fixed for the stroke.

    Parameters
    ----------
    constraint : None, str or array_like of shape (3,)
        ``None`` (free), an axis in view space, ``"view-x|y|z"``, ``"body-x|y|z"`` (the
        object's axes at the press), ``"nearest-view"`` or ``"nearest-body"``.
    press_point : array_like, shape (3,)
        The press point on the ball, for the ``nearest-*`` choice.
    body_orientation : array_like, shape (4,)
        The object's orientation in view space at the press.

    Returns
    -------
    ndarray of shape (3,), or None
    """
    if constraint is None:
        return None
    if isinstance(constraint, str):
        view_axes = np.eye(3)
        body_axes = matrix_from_quaternion(body_orientation).T  # rows: the object's axes
        named = {"view": view_axes, "body": body_axes}
        kind, _, which = constraint.partition("-")
        if kind == "nearest" and which in named:
            candidates = named[which]
            return np.asarray(candidates[nearest_axis(press_point, candidates)])
        if kind in named and which in ("x", "y", "z"):
            return np.asarray(named[kind]["xyz".index(which)])
        raise ValueError(
            f"unknown constraint {constraint!r}: use one of {', '.join(CONSTRAINT_NAMES)}"
        )
    return unit_vector(constraint)


def cumulative_product(q: ArrayLike) -> Array:
    """Running products ``out[k] = q[k] q[k−1] … q[0]`` (later rotations applied last).

    A Hillis–Steele scan: ``⌈log₂ N⌉`` vectorised passes instead of N dependent products.

    Parameters
    ----------
    q : array_like, shape (N, 4)

    Returns
    -------
    ndarray, shape (N, 4)
        Renormalised to unit length.
    """
    out = np.array(q, dtype=np.float64)
    step = 1
    while step < len(out):
        out[step:] = quaternion_multiply(out[step:], out[:-step])
        step *= 2
    return quaternion_normalize(out) if len(out) else out


def drag_rotation(points: ArrayLike, mode: Mode) -> Array:
    """Rotation of the drag since the press, at every sample, in view space.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Unit points on the ball (lifted, constrained if the stroke is), ``points[0]`` the press.
    mode : {"shoemake", "sphere", "bell", "holroyd"}

    Returns
    -------
    ndarray, shape (N, 4)
        ``q_drag`` with ``q_drag[0]`` the identity; the orientation is ``q_drag · q_down``.
    """
    points = np.asarray(points, dtype=np.float64)
    if mode in _TWICE_THE_ARC:
        p0 = points[:1]
        q = np.concatenate(
            [np.sum(p0 * points, axis=-1, keepdims=True), np.cross(p0, points)], axis=-1
        )
        return quaternion_normalize(q)
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}: use one of {', '.join(MODES)}")
    steps = quaternion_from_vectors(points[:-1], points[1:])
    return cumulative_product(np.concatenate([IDENTITY[None], steps]))


def stroke_rotation(
    xy: ArrayLike,
    *,
    center: ArrayLike,
    radius: float,
    mode: Mode = "shoemake",
    constraint: Constraint = None,
    body_orientation: ArrayLike = IDENTITY,
) -> Array:
    """The drag rotation in view space at every sample of one stroke (press to release).

    Parameters
    ----------
    xy : array_like, shape (N, 2)
        Screen pixels, ``y`` down; ``xy[0]`` is the press.
    center : array_like, shape (2,)
        Ball centre in pixels.
    radius : float
        Ball radius in pixels.
    mode : {"shoemake", "sphere", "bell", "holroyd"}
    constraint : None, str or array_like
        See :func:`constraint_axis`.
    body_orientation : array_like, shape (4,)
        The object's orientation in view space at the press (for body constraints).

    Returns
    -------
    ndarray, shape (N, 4)
    """
    points = lift_to_ball(ball_coordinates(xy, center, radius), mode)
    axis = constraint_axis(constraint, points[0], body_orientation)
    if axis is not None:
        points = constrain_to_axis(points, axis)
    return drag_rotation(points, mode)
