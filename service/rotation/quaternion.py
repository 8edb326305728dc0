"""Unit quaternions ``[w, x, y, z]`` (scalar first) over numpy arrays.

Every function broadcasts over leading axes: a quaternion argument has shape ``(..., 4)``,
a vector ``(..., 3)``, a rotation matrix ``(..., 3, 3)``. Quaternions rotate column vectors,
``p' = q p q⁻¹``, and ``quaternion_multiply(a, b)`` applies ``b`` first.

scipy's :class:`~scipy.spatial.transform.Rotation` is used where its algorithms matter
(matrix → quaternion near 180°); the conversion to its ``[x, y, z, w]`` order happens only
inside this module.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

__all__ = [
    "IDENTITY",
    "angle_between",
    "as_quaternions",
    "axis_angle_from_quaternion",
    "make_sign_continuous",
    "matrix_from_axis_angle",
    "matrix_from_quaternion",
    "quaternion_conjugate",
    "quaternion_from_axis_angle",
    "quaternion_from_matrix",
    "quaternion_from_rotation",
    "quaternion_from_vectors",
    "quaternion_inverse",
    "quaternion_multiply",
    "quaternion_normalize",
    "rotate_vectors",
    "rotation_from_quaternion",
    "transform_from_quaternion",
    "unit_vector",
]

Array = NDArray[np.float64]

IDENTITY: Array = np.array([1.0, 0.0, 0.0, 0.0])


def as_quaternions(q: ArrayLike) -> Array:
    """Return ``q`` as a float array whose last axis has length 4.

    Raises
    ------
    ValueError
        If the last axis is not of length 4.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.ndim == 0 or q.shape[-1] != 4:
        raise ValueError(f"a quaternion array must have shape (..., 4), got {q.shape}")
    return q


def _vector_norm(v: Array) -> Array:
    return np.asarray(np.linalg.norm(v, axis=-1))


def unit_vector(v: ArrayLike) -> Array:
    """A direction of any finite size as a unit vector, without overflow or underflow.

    Scaling by the largest component first keeps ``(1e308, 1e308, 0)`` and ``(5e-324, 0, 0)``
    as good directions as ``(1, 1, 0)`` and ``(1, 0, 0)``.

    Parameters
    ----------
    v : array_like, shape (3,)

    Returns
    -------
    ndarray, shape (3,)

    Raises
    ------
    ValueError
        For a zero or non-finite vector.
    """
    vector = np.asarray(v, dtype=np.float64)
    largest = float(np.max(np.abs(vector))) if vector.size else 0.0
    if vector.shape != (3,) or not np.isfinite(largest) or largest == 0.0:
        raise ValueError(f"a direction must be a non-zero finite 3-vector, got {v!r}")
    scaled = vector / largest
    return np.asarray(scaled / np.linalg.norm(scaled))


def quaternion_multiply(q1: ArrayLike, q2: ArrayLike) -> Array:
    """Hamilton product ``q1 q2``: the rotation ``q2`` followed by ``q1``.

    ``(s1, v1)(s2, v2) = (s1 s2 − v1·v2, s1 v2 + s2 v1 + v1 × v2)``.

    Parameters
    ----------
    q1, q2 : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    a, b = as_quaternions(q1), as_quaternions(q2)
    s1, v1 = a[..., :1], a[..., 1:]
    s2, v2 = b[..., :1], b[..., 1:]
    scalar = s1 * s2 - np.sum(v1 * v2, axis=-1, keepdims=True)
    vector = s1 * v2 + s2 * v1 + np.cross(v1, v2)
    return np.concatenate([np.broadcast_to(scalar, (*vector.shape[:-1], 1)), vector], axis=-1)


def quaternion_conjugate(q: ArrayLike) -> Array:
    """Conjugate ``(s, −v)``, the inverse of a unit quaternion. Shape (..., 4)."""
    return as_quaternions(q) * np.array([1.0, -1.0, -1.0, -1.0])


def quaternion_inverse(q: ArrayLike) -> Array:
    """Reciprocal ``q̄ / ‖q‖²`` of any non-zero quaternion. Shape (..., 4)."""
    q = as_quaternions(q)
    return quaternion_conjugate(q) / np.sum(q * q, axis=-1, keepdims=True)


def quaternion_normalize(q: ArrayLike) -> Array:
    """Scale to unit length. Shape (..., 4).

    Raises
    ------
    ValueError
        If any quaternion is zero (it has no direction to keep).
    """
    q = as_quaternions(q)
    norm = _vector_norm(q)[..., None]
    if np.any(norm == 0.0):
        raise ValueError("cannot normalize a zero quaternion")
    return q / norm


def rotate_vectors(q: ArrayLike, v: ArrayLike) -> Array:
    """Rotate vectors by unit quaternions: ``v' = q v q⁻¹``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
    v : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    q = as_quaternions(q)
    v = np.asarray(v, dtype=np.float64)
    w, u = q[..., :1], q[..., 1:]
    # Expanded q v q⁻¹ for unit q: two cross products instead of two quaternion products.
    t = 2.0 * np.cross(u, v)
    return np.asarray(v + w * t + np.cross(u, t))


def matrix_from_quaternion(q: ArrayLike) -> Array:
    """Rotation matrix ``M`` with ``p' = M p`` of unit quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    q = as_quaternions(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def transform_from_quaternion(q: ArrayLike) -> Array:
    """Homogeneous 4×4 rotation (no translation) of unit quaternions. Shape (..., 4, 4)."""
    m = matrix_from_quaternion(q)
    out = np.zeros((*m.shape[:-2], 4, 4))
    out[..., :3, :3] = m
    out[..., 3, 3] = 1.0
    return out


def rotation_from_quaternion(q: ArrayLike) -> Rotation:
    """scipy ``Rotation`` of scalar-first quaternions, shape (4,) or (N, 4)."""
    return Rotation.from_quat(as_quaternions(q), scalar_first=True)


def quaternion_from_rotation(rotation: Rotation) -> Array:
    """Scalar-first quaternions of a scipy ``Rotation``, shape (4,) or (N, 4)."""
    return np.asarray(rotation.as_quat(scalar_first=True))


def quaternion_from_matrix(m: ArrayLike) -> Array:
    """Unit quaternions of rotation matrices, exact near 180°.

    Parameters
    ----------
    m : array_like, shape (..., 3, 3) or (..., 4, 4)
        Rotations acting on column vectors; of a 4×4 matrix only the upper-left 3×3 is read.

    Returns
    -------
    ndarray, shape (..., 4)
        With ``w ≥ 0``.
    """
    m = np.asarray(m, dtype=np.float64)
    if m.ndim < 2 or m.shape[-2:] not in ((3, 3), (4, 4)):
        raise ValueError(
            f"a rotation matrix must have shape (..., 3, 3) or (..., 4, 4), got {m.shape}"
        )
    lead = m.shape[:-2]
    flat = m[..., :3, :3].reshape(-1, 3, 3)
    # scipy picks the largest of w², x², y², z² to divide by, so angles near π stay exact.
    q = quaternion_from_rotation(Rotation.from_matrix(flat))
    q = np.where(q[:, :1] < 0.0, -q, q)
    return q.reshape(*lead, 4)


def quaternion_from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> Array:
    """``(cos θ/2, sin θ/2 ê)`` for a rotation by ``angle`` radians about ``axis``.

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Need not be unit length; must not be zero.
    angle : array_like, shape (...)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    axis = np.asarray(axis, dtype=np.float64)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    norm = _vector_norm(axis)[..., None]
    if np.any(norm == 0.0):
        raise ValueError("a rotation axis must not be the zero vector")
    vector = np.sin(half) * axis / norm
    return np.concatenate([np.broadcast_to(np.cos(half), (*vector.shape[:-1], 1)), vector], axis=-1)


def axis_angle_from_quaternion(q: ArrayLike) -> tuple[Array, Array]:
    """Unit axis and angle in ``[0, π]`` of unit quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    axis : ndarray, shape (..., 3)
        ``[1, 0, 0]`` where the rotation is the identity.
    angle : ndarray, shape (...)
    """
    q = as_quaternions(q)
    q = np.where(q[..., :1] < 0.0, -q, q)
    sin_half = _vector_norm(q[..., 1:])
    angle = 2.0 * np.arctan2(sin_half, q[..., 0])
    safe = np.where(sin_half > 0.0, sin_half, 1.0)[..., None]
    axis = np.where(sin_half[..., None] > 0.0, q[..., 1:] / safe, np.array([1.0, 0.0, 0.0]))
    return axis, angle


def matrix_from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> Array:
    """The lecture's 4×4 rotation matrix ``M`` (OpenGL's ``glRotate``) about ``axis``.

    Built from ``p' = cos θ p + (1 − cos θ)(ê·p) ê + sin θ (ê × p)``; the columns are
    ``p'(e_x), p'(e_y), p'(e_z)``. (The lecture's slide prints ``− e_x sin θ`` in row 3,
    column 2; the formula it is derived from gives ``+ e_x sin θ``, as ``glRotate`` does.)

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Need not be unit length; must not be zero.
    angle : array_like, shape (...)
        Radians.

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    axis = np.asarray(axis, dtype=np.float64)
    norm = _vector_norm(axis)[..., None]
    if np.any(norm == 0.0):
        raise ValueError("a rotation axis must not be the zero vector")
    e = axis / norm
    theta = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(theta)[..., None, None], np.sin(theta)[..., None, None]
    outer = e[..., :, None] * e[..., None, :]
    ex, ey, ez = np.moveaxis(e, -1, 0)
    zero = np.zeros_like(ex)
    cross = np.stack(
        [
            np.stack([zero, -ez, ey], -1),
            np.stack([ez, zero, -ex], -1),
            np.stack([-ey, ex, zero], -1),
        ],
        axis=-2,
    )
    m3 = c * np.eye(3) + (1.0 - c) * outer + s * cross
    out = np.zeros((*m3.shape[:-2], 4, 4))
    out[..., :3, :3] = m3
    out[..., 3, 3] = 1.0
    return out


def quaternion_from_vectors(a: ArrayLike, b: ArrayLike) -> Array:
    """The shortest rotation taking unit vector ``a`` to unit vector ``b`` (once the arc).

    ``normalize(1 + a·b, a × b)``: the half-way trick, exact for small arcs. Near opposite
    vectors ``1 + a·b`` cancels to nothing, so it is taken as ``|a × b|² / (1 − a·b)`` there,
    which is the same number without the cancellation. For opposite vectors, where the axis
    is undefined, it turns by π about an axis perpendicular to ``a``.

    Parameters
    ----------
    a, b : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    cos = np.sum(a * b, axis=-1, keepdims=True)
    cross = np.cross(a, b)
    sin2 = np.sum(cross * cross, axis=-1, keepdims=True)
    w = 1.0 + cos
    np.divide(sin2, 1.0 - cos, out=w, where=cos < 0.0)
    q = np.concatenate([w, cross], axis=-1)
    norm = _vector_norm(q)
    opposite = norm < 1e-12
    if np.any(opposite):
        # Cross with the coordinate axis least aligned with a: never parallel to it.
        helper = np.eye(3)[np.argmin(np.abs(a), axis=-1)]
        perpendicular = np.cross(a, helper)
        perpendicular /= _vector_norm(perpendicular)[..., None]
        half_turn = np.concatenate([np.zeros_like(norm)[..., None], perpendicular], axis=-1)
        q = np.where(opposite[..., None], half_turn, q)
        norm = np.where(opposite, 1.0, norm)
    return np.asarray(q / norm[..., None])


def angle_between(q1: ArrayLike, q2: ArrayLike) -> Array:
    """Rotation angle in ``[0, π]`` between orientations: ``2 acos(|q1·q2|)``.

    Computed as ``2 atan2(‖v‖, |w|)`` of ``q1⁻¹ q2`` so that it stays exact for tiny angles,
    where ``acos`` loses half the digits. ``q`` and ``−q`` are the same orientation.

    Parameters
    ----------
    q1, q2 : array_like, shape (..., 4)
        Unit quaternions.

    Returns
    -------
    ndarray, shape (...)
    """
    r = quaternion_multiply(quaternion_conjugate(q1), q2)
    return np.asarray(2.0 * np.arctan2(_vector_norm(r[..., 1:]), np.abs(r[..., 0])))


def make_sign_continuous(q: ArrayLike) -> Array:
    """Flip signs along axis 0 so that each ``q[i] · q[i-1] ≥ 0``.

    Interpolating between sign-continuous keys takes the short way. The first quaternion is
    kept as given.

    Parameters
    ----------
    q : array_like, shape (N, 4)

    Returns
    -------
    ndarray, shape (N, 4)
    """
    q = as_quaternions(q)
    if len(q) < 2:
        return q.copy()
    steps = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0.0, -1.0, 1.0)
    # Flipping q[i] also flips the sign of the next dot product, hence the running product.
    signs = np.concatenate([[1.0], np.cumprod(steps)])
    return np.asarray(q * signs[:, None])
