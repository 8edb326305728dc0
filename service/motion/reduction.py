"""Keyframe reduction: keep few samples, so that interpolating them reproduces all of them.

The bound is checked at every original sample: the orientation interpolated from the kept
keyframes is within ``tolerance`` (radians) of the sample's. With slerp the test needs no
``acos``: the angle between unit quaternions is at most ``τ`` exactly when
``|q₁·q₂| ≥ cos(τ/2)``.

A greedy furthest-reach search keeps close to the fewest keys: each key reaches as far as
the bound allows, found by trying the previous key's reach, doubling, then bisecting. It is
sequential — one span test after another, each over the samples it spans — so it runs
compiled (numba): a 2 000-sample drag reduces in about half a millisecond, where the
vectorised block search it replaced took 13 ms of numpy calls. The largest error left is
then measured once, vectorised.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ..rotation import Interpolation, angle_between, sample_keyframes, slerp
from ..rotation.quaternion import Array

__all__ = ["compile_reduction", "interpolation_errors", "reduce_keyframes"]

Indices = NDArray[np.intp]

# The spline moves every key's neighbourhood when one key is added; a few passes settle it.
_SPLINE_REFINEMENT_PASSES = 50


def interpolation_errors(
    times: Array, orientations: Array, keys: Indices, interpolation: Interpolation = "slerp"
) -> Array:
    """Angle (radians) between each sample and the motion interpolated from ``keys``.

    Parameters
    ----------
    times : ndarray, shape (N,)
    orientations : ndarray, shape (N, 4)
    keys : ndarray of int, shape (K,)
        Increasing indices into the samples.
    interpolation : {"slerp", "spline"}

    Returns
    -------
    ndarray, shape (N,)
    """
    interpolated = sample_keyframes(times[keys], orientations[keys], times, interpolation)
    return angle_between(interpolated, orientations)


def _span_dots(
    times: Array, orientations: Array, starts: Indices, ends: Indices
) -> tuple[Array, Indices]:
    """``|slerp · sample|`` at every sample strictly between ``starts[i]`` and ``ends[i]``.

    The slerped quaternion is never formed: its dot product with a sample is
    ``w₀ (q₀·q) + w₁ (q₁·q)``, and the angle between the keys is computed once per span.
    Returns the dots and the sample indices they belong to.
    """
    q0, q1 = orientations[starts], orientations[ends]
    q1 = np.where(np.einsum("ij,ij->i", q0, q1)[:, None] < 0.0, -q1, q1)
    theta = 2.0 * np.arctan2(np.linalg.norm(q0 - q1, axis=1), np.linalg.norm(q0 + q1, axis=1))
    tiny = theta < 1e-9
    sin_theta = np.sin(np.where(tiny, 1.0, theta))
    lengths = ends - starts - 1
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    span = np.repeat(np.arange(len(starts)), lengths)
    samples = np.arange(lengths.sum()) - offsets[span] + starts[span] + 1
    t0 = times[starts][span]
    u = (times[samples] - t0) / (times[ends][span] - t0)
    q = orientations[samples]
    th, st, small = theta[span], sin_theta[span], tiny[span]
    w0 = np.where(small, 1.0 - u, np.sin((1.0 - u) * th) / st)
    w1 = np.where(small, u, np.sin(u * th) / st)
    dot = w0 * np.einsum("ij,ij->i", q0[span], q) + w1 * np.einsum("ij,ij->i", q1[span], q)
    return np.abs(dot), samples


def _max_slerp_error(times: Array, orientations: Array, keys: Indices) -> float:
    """The largest angle between a sample and the slerp of ``keys``: the worst sample found by
    the cheap dot product, its angle then measured exactly."""
    inner = np.flatnonzero(np.diff(keys) > 1)
    if len(inner) == 0:
        return 0.0
    dots, samples = _span_dots(times, orientations, keys[inner], keys[inner + 1])
    worst = samples[np.argmin(dots)]
    span = np.searchsorted(keys, worst) - 1
    a, b = keys[span], keys[span + 1]
    u = (times[worst] - times[a]) / (times[b] - times[a])
    return float(angle_between(slerp(orientations[a], orientations[b], u), orientations[worst]))


@njit(cache=True)
def _span_holds(  # pragma: no cover - compiled
    times: Array, orientations: Array, a: int, b: int, cos_half_tolerance: float
) -> bool:
    """Whether slerp from key ``a`` to key ``b`` stays within the bound at every sample between.

    The same test as :func:`_span_dots`, one sample at a time, stopping at the first miss.
    """
    w0, x0, y0, z0 = orientations[a]
    w1, x1, y1, z1 = orientations[b]
    if w0 * w1 + x0 * x1 + y0 * y1 + z0 * z1 < 0.0:
        w1, x1, y1, z1 = -w1, -x1, -y1, -z1
    minus = math.sqrt((w0 - w1) ** 2 + (x0 - x1) ** 2 + (y0 - y1) ** 2 + (z0 - z1) ** 2)
    plus = math.sqrt((w0 + w1) ** 2 + (x0 + x1) ** 2 + (y0 + y1) ** 2 + (z0 + z1) ** 2)
    theta = 2.0 * math.atan2(minus, plus)
    tiny = theta < 1e-9
    sin_theta = 1.0 if tiny else math.sin(theta)
    t0, duration = times[a], times[b] - times[a]
    for i in range(a + 1, b):
        u = (times[i] - t0) / duration
        if tiny:
            k0, k1 = 1.0 - u, u
        else:
            k0, k1 = math.sin((1.0 - u) * theta) / sin_theta, math.sin(u * theta) / sin_theta
        w, x, y, z = orientations[i]
        dot = k0 * (w0 * w + x0 * x + y0 * y + z0 * z) + k1 * (w1 * w + x1 * x + y1 * y + z1 * z)
        if abs(dot) < cos_half_tolerance:
            return False
    return True


@njit(cache=True)
def _greedy_keys(  # pragma: no cover - compiled
    times: Array, orientations: Array, cos_half_tolerance: float
) -> Indices:
    """Furthest-reach greedy: from each key, the longest span found to hold by trying the
    previous reach, doubling while it holds, then bisecting between what held and what failed."""
    n = len(times)
    keys = np.empty(n, dtype=np.intp)
    keys[0], count, key, guess = 0, 1, 0, 2
    while key < n - 1:
        room = n - 1 - key
        valid, invalid = 1, room + 1  # longest span known to hold; shortest known to fail
        trial = min(guess, room)
        while trial > valid:
            if not _span_holds(times, orientations, key, key + trial, cos_half_tolerance):
                invalid = trial
                break
            valid = trial
            trial = min(2 * trial, room)
        while invalid - valid > 1:
            middle = (valid + invalid) // 2
            if _span_holds(times, orientations, key, key + middle, cos_half_tolerance):
                valid = middle
            else:
                invalid = middle
        key += valid
        keys[count] = key
        count += 1
        guess = max(valid, 2)
    return keys[:count]


def _refine_for_spline(
    times: Array, orientations: Array, keys: Indices, tolerance: float
) -> Indices:
    """Add the worst sample of each span the spline misses until it meets the bound."""
    for _ in range(_SPLINE_REFINEMENT_PASSES):
        errors = interpolation_errors(times, orientations, keys, "spline")
        if errors.max() <= tolerance:
            break
        span = np.searchsorted(keys, np.arange(len(times)), side="right") - 1
        bad = errors > tolerance
        # The worst sample per offending span: sort by (span, error), take each span's last.
        order = np.lexsort((errors[bad], span[bad]))
        candidates = np.flatnonzero(bad)[order]
        last_of_span = np.concatenate([span[candidates][1:] != span[candidates][:-1], [True]])
        keys = np.union1d(keys, candidates[last_of_span])
    return keys


def compile_reduction() -> None:
    """Compile the greedy search now (or load it from numba's cache, next to this module), so
    that a server's first request does not pay for it (about 2 s the first time)."""
    times = np.arange(3, dtype=np.float64)
    orientations = np.tile([1.0, 0.0, 0.0, 0.0], (3, 1))
    _greedy_keys(times, orientations, 0.5)


def reduce_keyframes(
    times: Array,
    orientations: Array,
    tolerance: float,
    interpolation: Interpolation = "slerp",
) -> tuple[Indices, float]:
    """Indices of the samples to keep as keyframes, and the largest error they leave.

    Parameters
    ----------
    times : ndarray, shape (N,)
        Strictly increasing.
    orientations : ndarray, shape (N, 4)
        Unit quaternions, sign-continuous.
    tolerance : float
        Radians; every sample is reproduced within it. The first and last samples are kept.
    interpolation : {"slerp", "spline"}
        How the keys will be interpolated. For the spline, the slerp keys are refined by
        adding samples where the spline strays.

    Returns
    -------
    keys : ndarray of int, shape (K,)
    max_error : float
        Radians, over all samples; at most ``tolerance``.
    """
    if not tolerance > 0.0:
        raise ValueError(f"the tolerance must be positive, got {tolerance}")
    # A 0.1 % margin, so that rounding in the test never lets the reported error exceed it.
    cos_half_tolerance = float(np.cos(0.5 * tolerance * (1.0 - 1e-3)))
    keys = _greedy_keys(
        np.ascontiguousarray(times, dtype=np.float64),
        np.ascontiguousarray(orientations, dtype=np.float64),
        cos_half_tolerance,
    )
    if interpolation == "spline":
        keys = _refine_for_spline(times, orientations, keys, tolerance)
        return keys, float(interpolation_errors(times, orientations, keys, "spline").max())
    return keys, _max_slerp_error(times, orientations, keys)
