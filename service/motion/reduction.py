"""Keyframe reduction: keep few samples, so that interpolating them reproduces all of them.

The bound is checked at every original sample: the orientation interpolated from the kept
keyframes is within ``tolerance`` (radians) of the sample's. With slerp the test needs no
``acos``: the angle between unit quaternions is at most ``τ`` exactly when
``|q₁·q₂| ≥ cos(τ/2)``.

The search removes keys in parallel rounds rather than one at a time: in each round every
other key is a candidate, its removal is tested against all the samples its two neighbours
would then span, and all removals that pass are made together (their spans do not overlap).
Keys that failed are tested again only once a neighbour has gone. The result is *locally
minimal* (no single key can go) and in practice within a few per cent of a greedy
furthest-reach search, in ``O(N log N)`` vectorised work instead of ``O(N·L)`` Python steps.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..rotation import Interpolation, angle_between, sample_keyframes, slerp
from ..rotation.quaternion import Array

__all__ = ["interpolation_errors", "reduce_keyframes"]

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


def _spans(starts: Indices, ends: Indices) -> tuple[Indices, Indices, Indices]:
    """Flattened indices strictly between each ``starts[i]`` and ``ends[i]``.

    Returns the sample indices, the span each belongs to, and where each span begins.
    """
    lengths = ends - starts - 1
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    span = np.repeat(np.arange(len(starts)), lengths)
    samples = np.arange(lengths.sum()) - offsets[span] + starts[span] + 1
    return samples, span, offsets


def _reduce_slerp(times: Array, orientations: Array, cos_half_tolerance: float) -> Indices:
    keys = np.arange(len(times))
    dirty = np.ones(len(times), dtype=bool)  # may be removable: untested since a neighbour changed
    parity = 1
    while len(keys) > 2 and dirty[keys[1:-1]].any():
        positions = np.arange(parity, len(keys) - 1, 2)
        positions = positions[(positions > 0) & dirty[keys[positions]]]
        parity ^= 1
        if len(positions) == 0:
            continue
        before, after = keys[positions - 1], keys[positions + 1]
        samples, span, offsets = _spans(before, after)
        t0, t1 = times[before][span], times[after][span]
        interpolated = slerp(
            orientations[before][span], orientations[after][span], (times[samples] - t0) / (t1 - t0)
        )
        close = np.abs(np.sum(interpolated * orientations[samples], axis=-1)) >= cos_half_tolerance
        removable = np.logical_and.reduceat(close, offsets)
        dirty[keys[positions[~removable]]] = False
        removed = positions[removable]
        dirty[keys[removed - 1]] = True
        dirty[keys[removed + 1]] = True
        keys = np.delete(keys, removed)
    return keys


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
    keys = _reduce_slerp(times, orientations, float(np.cos(0.5 * tolerance)))
    if interpolation == "spline":
        keys = _refine_for_spline(times, orientations, keys, tolerance)
    errors = interpolation_errors(times, orientations, keys, interpolation)
    return keys, float(errors.max())
