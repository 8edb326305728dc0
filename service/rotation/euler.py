"""Euler angles for all twelve axis sequences, with unwrapped curves and gimbal-lock flags.

A sequence is three letters from ``XYZ`` with no letter repeated next to itself. Upper case
is *intrinsic* (each rotation about the axes as already rotated: ``"XYZ"`` is
``R = Rx(a) Ry(b) Rz(c)``), lower case is *extrinsic* (about the fixed world axes: ``"xyz"`` is
``R = Rz(c) Ry(b) Rx(a)``), as in scipy.

Gimbal lock is the lecture's singularity: when the middle angle makes the first and third axes
coincide (``±90°`` for Tait–Bryan sequences such as ``XYZ``, ``0°`` or ``180°`` for proper
Euler sequences such as ``ZXZ``), only the sum or difference of the outer angles is defined.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from itertools import permutations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from .quaternion import Array, as_quaternions, quaternion_from_rotation, rotation_from_quaternion

__all__ = [
    "GIMBAL_LOCK_TOLERANCE_DEG",
    "SEQUENCES",
    "EulerCurve",
    "check_sequence",
    "euler_curve_from_quaternions",
    "euler_from_quaternion",
    "gimbal_lock_mask",
    "quaternion_from_euler",
]

_TAIT_BRYAN = ["".join(p) for p in permutations("XYZ")]
_PROPER = [a + b + a for a in "XYZ" for b in "XYZ" if a != b]
#: The twelve intrinsic sequences; their lower-case spellings are the extrinsic ones.
SEQUENCES: tuple[str, ...] = tuple(_TAIT_BRYAN + _PROPER)

#: A middle angle this close to the singularity is flagged as gimbal lock. At 0.5° the outer
#: angles already move 115× faster than the orientation does.
GIMBAL_LOCK_TOLERANCE_DEG = 0.5


def check_sequence(sequence: str) -> str:
    """Return ``sequence`` if it names one of the 24 Euler conventions, else raise ValueError."""
    if not isinstance(sequence, str) or sequence.upper() not in SEQUENCES:
        raise ValueError(
            f"unknown Euler sequence {sequence!r}: use one of {', '.join(SEQUENCES)} "
            "(upper case intrinsic, lower case extrinsic)"
        )
    if not (sequence.isupper() or sequence.islower()):
        raise ValueError(f"Euler sequence {sequence!r} mixes upper and lower case")
    return sequence


def _is_proper(sequence: str) -> bool:
    return sequence[0].upper() == sequence[2].upper()


def quaternion_from_euler(angles: ArrayLike, sequence: str, *, degrees: bool = False) -> Array:
    """Unit quaternions of Euler angles.

    Parameters
    ----------
    angles : array_like, shape (3,) or (N, 3)
    sequence : str
        One of :data:`SEQUENCES`, upper case intrinsic, lower case extrinsic.
    degrees : bool
        Angles in degrees instead of radians.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
    """
    rotation = Rotation.from_euler(check_sequence(sequence), angles, degrees=degrees)
    return quaternion_from_rotation(rotation)


def gimbal_lock_mask(
    angles: ArrayLike, sequence: str, *, tolerance_deg: float = GIMBAL_LOCK_TOLERANCE_DEG
) -> NDArray[np.bool_]:
    """Where the middle angle (radians) lies within ``tolerance_deg`` of the singularity.

    Parameters
    ----------
    angles : array_like, shape (..., 3)
        Radians.

    Returns
    -------
    ndarray of bool, shape (...)
    """
    middle = np.asarray(angles, dtype=np.float64)[..., 1]
    bound = np.sin(np.radians(tolerance_deg))
    distance = (
        np.abs(np.sin(middle)) if _is_proper(check_sequence(sequence)) else np.abs(np.cos(middle))
    )
    return np.asarray(distance <= bound)


def euler_from_quaternion(q: ArrayLike, sequence: str, *, degrees: bool = False) -> Array:
    """Euler angles of unit quaternions, one canonical solution each.

    The middle angle lies in ``[−π/2, π/2]`` (Tait–Bryan) or ``[0, π]`` (proper); the outer
    ones in ``(−π, π]``. At gimbal lock the third angle is 0 (intrinsic) and the first
    carries the rotation; :func:`gimbal_lock_mask` tells where. No warning is emitted.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
    """
    rotation = rotation_from_quaternion(q)
    with warnings.catch_warnings():
        # Gimbal lock is reported by gimbal_lock_mask, not as a library warning.
        warnings.simplefilter("ignore", UserWarning)
        return np.asarray(rotation.as_euler(check_sequence(sequence), degrees=degrees))


@dataclass(frozen=True)
class EulerCurve:
    """Euler angles along a sequence of orientations, continuous from value to value.

    Attributes
    ----------
    sequence : str
    angles : ndarray, shape (N, 3)
        Radians, unwrapped: no jumps of 2π, and the branch of the two equivalent solutions
        (and, at gimbal lock, the split between the outer angles) chosen nearest the
        previous value.
    gimbal_lock : ndarray of bool, shape (N,)
    """

    sequence: str
    angles: Array
    gimbal_lock: NDArray[np.bool_]

    @property
    def degrees(self) -> Array:
        """``angles`` in degrees, shape (N, 3)."""
        return np.degrees(self.angles)


def _alternative_solution(angles: Array, proper: bool) -> Array:
    """The second Euler triple of the same rotations, shape (N, 3)."""
    a, b, c = angles.T
    middle = -b if proper else np.pi - b
    return np.stack([a + np.pi, middle, c + np.pi], axis=-1)


def _nearest_turn(value: Array, reference: Array) -> Array:
    """``value`` shifted by whole turns to lie within π of ``reference``."""
    return value + 2.0 * np.pi * np.round((reference - value) / (2.0 * np.pi))


def _locked_split_sign(sequence: str, angles: Array) -> float:
    """``s`` such that at lock ``(a + δ, b, c + s δ)`` is the same rotation as ``(a, b, c)``."""
    base = Rotation.from_euler(sequence, angles)
    plus = Rotation.from_euler(sequence, angles + np.array([0.1, 0.0, 0.1]))
    return 1.0 if (base.inv() * plus).magnitude() < 1e-6 else -1.0


def euler_curve_from_quaternions(
    q: ArrayLike, sequence: str, *, tolerance_deg: float = GIMBAL_LOCK_TOLERANCE_DEG
) -> EulerCurve:
    """Unwrapped Euler curve of a sequence of orientations (e.g. animation frames).

    Each value is chosen, among all Euler triples of its orientation, nearest the previous
    one, so that curve editors and ``xformOp:rotateXYZ`` samples do not jump. Exactly at
    gimbal lock the third angle holds its previous value and the first takes up the rest.

    Parameters
    ----------
    q : array_like, shape (N, 4)
    sequence : str
    tolerance_deg : float
        Half-width of the gimbal-lock band around the singular middle angle.

    Returns
    -------
    EulerCurve
    """
    q = as_quaternions(q).reshape(-1, 4)
    sequence = check_sequence(sequence)
    canonical = np.atleast_2d(euler_from_quaternion(q, sequence))
    locked = gimbal_lock_mask(canonical, sequence, tolerance_deg=tolerance_deg)
    exactly_locked = gimbal_lock_mask(canonical, sequence, tolerance_deg=1e-6)
    alternative = _alternative_solution(canonical, _is_proper(sequence))
    out = np.empty_like(canonical)
    # A sequential choice: each value depends on the one chosen before it.
    previous = canonical[0]
    for i in range(len(canonical)):
        candidates = [canonical[i], alternative[i]]
        if exactly_locked[i] and i > 0:
            sign = _locked_split_sign(sequence, canonical[i])
            candidates = [c + (previous[2] - c[2]) * np.array([sign, 0.0, 1.0]) for c in candidates]
        shifted = [_nearest_turn(c, previous) for c in candidates]
        best = min(shifted, key=lambda c: float(np.sum(np.abs(c - previous))))
        out[i] = previous = best
    return EulerCurve(sequence=sequence, angles=out, gimbal_lock=locked)
