"""Interpolation of orientation keyframes: slerp, a C² rotation spline, and frame times.

:func:`slerp` is the great-circle interpolation that USD applies between ``quatf`` time
samples (``GfSlerp``: short way, constant angular speed), so frames sampled here and a USD
reader evaluating the same keys see the same motion.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import RotationSpline

from .quaternion import (
    Array,
    as_quaternions,
    make_sign_continuous,
    quaternion_from_rotation,
    rotation_from_quaternion,
)

__all__ = [
    "INTERPOLATIONS",
    "Interpolation",
    "frame_times",
    "frames_for",
    "sample_keyframes",
    "slerp",
]

Interpolation = Literal["slerp", "spline"]
INTERPOLATIONS: tuple[Interpolation, ...] = ("slerp", "spline")


def slerp(q0: ArrayLike, q1: ArrayLike, u: ArrayLike) -> Array:
    """Spherical linear interpolation from ``q0`` (``u = 0``) to ``q1`` (``u = 1``), the short way.

    Exact at the endpoints (``q1`` possibly negated, the same rotation), unit length
    everywhere, and defined for ``q1 = ±q0``.

    Parameters
    ----------
    q0, q1 : array_like, shape (..., 4)
        Unit quaternions.
    u : array_like, shape (...)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    q0, q1 = as_quaternions(q0), as_quaternions(q1)
    u = np.asarray(u, dtype=np.float64)[..., None]
    q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0.0, -q1, q1)
    # The angle between the 4-vectors (half the rotation between the keys), from the chord:
    # exact where acos(q0·q1) is not.
    theta = 2.0 * np.arctan2(
        np.linalg.norm(q0 - q1, axis=-1, keepdims=True),
        np.linalg.norm(q0 + q1, axis=-1, keepdims=True),
    )
    tiny = theta < 1e-9
    sin_theta = np.sin(np.where(tiny, 1.0, theta))
    w0 = np.where(tiny, 1.0 - u, np.sin((1.0 - u) * theta) / sin_theta)
    w1 = np.where(tiny, u, np.sin(u * theta) / sin_theta)
    q = w0 * q0 + w1 * q1
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(u == 0.0, q0, np.where(u == 1.0, q1, q))


def sample_keyframes(
    key_times: ArrayLike,
    key_orientations: ArrayLike,
    times: ArrayLike,
    interpolation: Interpolation = "slerp",
) -> Array:
    """Orientations at ``times`` from keyframes, held constant outside the keyed range.

    Parameters
    ----------
    key_times : array_like, shape (K,)
        Strictly increasing.
    key_orientations : array_like, shape (K, 4)
        Unit quaternions.
    times : array_like, shape (M,)
    interpolation : {"slerp", "spline"}
        ``"spline"`` is scipy's C² :class:`~scipy.spatial.transform.RotationSpline` (it needs
        at least two keys; with fewer it falls back to slerp, which then is a constant).

    Returns
    -------
    ndarray, shape (M, 4)
        Sign-continuous along ``times`` when those increase.
    """
    key_times = np.asarray(key_times, dtype=np.float64)
    keys = make_sign_continuous(as_quaternions(key_orientations))
    times = np.clip(np.asarray(times, dtype=np.float64), key_times[0], key_times[-1])
    if interpolation == "spline" and len(keys) >= 2:
        spline = RotationSpline(key_times, rotation_from_quaternion(keys))
        out = quaternion_from_rotation(spline(times)).reshape(-1, 4)
        return make_sign_continuous(out)
    if interpolation not in INTERPOLATIONS:
        raise ValueError(
            f"unknown interpolation {interpolation!r}: use one of {', '.join(INTERPOLATIONS)}"
        )
    if len(keys) == 1:
        return np.repeat(keys, len(times), axis=0)
    segment = np.clip(np.searchsorted(key_times, times, side="right") - 1, 0, len(keys) - 2)
    t0, t1 = key_times[segment], key_times[segment + 1]
    return slerp(keys[segment], keys[segment + 1], (times - t0) / (t1 - t0))


def frames_for(duration: float, fps: float) -> float:
    """How many frames ``duration`` seconds give at ``fps``: ``floor(duration · fps) + 1``.

    A float, so that a price far beyond any limit (even ``inf``) can be told without
    overflow; a duration that is a whole number of frames up to rounding keeps its last frame.
    """
    product = duration * fps
    return math.floor(product + 1e-9) + 1.0 if math.isfinite(product) else math.inf


def frame_times(duration: float, fps: float) -> Array:
    """Frame times ``i / fps`` for ``i = 0 … floor(duration · fps)``.

    A duration that is a whole number of frames up to rounding (``1.5 s × 24``) keeps its
    last frame.

    Parameters
    ----------
    duration : float
        Seconds, ≥ 0.
    fps : float
        Frames per second, > 0.

    Returns
    -------
    ndarray, shape (F,)
    """
    if not fps > 0.0:
        raise ValueError(f"fps must be positive, got {fps}")
    return np.arange(int(frames_for(duration, fps))) / fps
