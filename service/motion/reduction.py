"""Keyframe reduction: keep few samples, so that interpolating them reproduces all of them.

The bound is checked at every original sample: the orientation interpolated from the kept
keyframes is within ``tolerance`` (radians) of the sample's. With slerp the test needs no
``acos``: the angle between unit quaternions is at most ``τ`` exactly when
``|q₁·q₂| ≥ cos(τ/2)``.

A greedy furthest-reach search (each key reaches as far as the bound allows) keeps close to
the fewest keys, but it is sequential: one span test after another. Here it runs in blocks
side by side. First a parallel decimation finds where the keys roughly fall: in rounds,
every other key is tested for removal against all the samples its neighbours would then
span, and all removals that pass are made together; this gives keys at power-of-two spacings,
up to twice too many. Every 32nd of those keys then bounds a block, and the greedy
search runs in all blocks at once, one vectorised span test per step for all of them. The cost
is at most one key per block over a single greedy pass, and a last decimation round drops
the boundaries that can go; all in ``O(N log N)`` vectorised work instead of ``O(N·L)``
Python steps.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..rotation import Interpolation, angle_between, sample_keyframes, slerp
from ..rotation.quaternion import Array

__all__ = ["interpolation_errors", "reduce_keyframes"]

Indices = NDArray[np.intp]

# The greedy pass restarts every this many decimated keys: at most one key per block is spent
# on its boundary (and dropped again if it can go), and the blocks search side by side, so the
# steps in sequence, ~5 per key of a block, set the latency of a short drag (~17 ms).
_KEYS_PER_BLOCK = 32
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
) -> tuple[Array, Indices, Indices]:
    """``|slerp · sample|`` at every sample strictly between ``starts[i]`` and ``ends[i]``.

    The slerped quaternion is never formed: its dot product with a sample is
    ``w₀ (q₀·q) + w₁ (q₁·q)``, and the angle between the keys is computed once per span.
    Returns the dots, the sample indices they belong to, and where each span's run begins.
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
    return np.abs(dot), samples, offsets


def _spans_within(
    times: Array, orientations: Array, starts: Indices, ends: Indices, cos_half_tolerance: float
) -> NDArray[np.bool_]:
    """Whether slerp from ``starts[i]`` to ``ends[i]`` stays within the bound at every sample
    strictly between them (each span must hold at least one)."""
    dots, _, offsets = _span_dots(times, orientations, starts, ends)
    return np.asarray(np.logical_and.reduceat(dots >= cos_half_tolerance, offsets))


def _max_slerp_error(times: Array, orientations: Array, keys: Indices) -> float:
    """The largest angle between a sample and the slerp of ``keys``: the worst sample found by
    the cheap dot product, its angle then measured exactly."""
    inner = np.flatnonzero(np.diff(keys) > 1)
    if len(inner) == 0:
        return 0.0
    dots, samples, _ = _span_dots(times, orientations, keys[inner], keys[inner + 1])
    worst = samples[np.argmin(dots)]
    span = np.searchsorted(keys, worst) - 1
    a, b = keys[span], keys[span + 1]
    u = (times[worst] - times[a]) / (times[b] - times[a])
    return float(angle_between(slerp(orientations[a], orientations[b], u), orientations[worst]))


def _decimate(
    times: Array,
    orientations: Array,
    cos_half_tolerance: float,
    keys: Indices | None = None,
    rounds: int | None = None,
) -> Indices:
    """Remove every other key in parallel rounds while the spans left stay within the bound.

    Starts from every sample, or from ``keys``; runs until nothing more can go, or ``rounds``.
    """
    keys = np.arange(len(times)) if keys is None else keys
    dirty = np.ones(len(times), dtype=bool)  # may be removable: untested since a neighbour changed
    parity = 1
    while len(keys) > 2 and dirty[keys[1:-1]].any() and rounds != 0:
        rounds = None if rounds is None else rounds - 1
        positions = np.arange(parity, len(keys) - 1, 2)
        positions = positions[(positions > 0) & dirty[keys[positions]]]
        parity ^= 1
        if len(positions) == 0:
            continue
        removable = _spans_within(
            times, orientations, keys[positions - 1], keys[positions + 1], cos_half_tolerance
        )
        dirty[keys[positions[~removable]]] = False
        removed = positions[removable]
        dirty[keys[removed - 1]] = True
        dirty[keys[removed + 1]] = True
        keys = np.delete(keys, removed)
    return keys


def _greedy_between(
    times: Array, orientations: Array, boundaries: Indices, cos_half_tolerance: float
) -> Indices:
    """Furthest-reach greedy from each boundary to the next, all blocks searching at once.

    Within a block each key reaches as far as a doubling-then-bisecting search finds valid;
    the blocks advance together, one vectorised span test per step for all of them.
    """
    start, end = boundaries[:-1].copy(), boundaries[1:]
    valid = np.ones(len(start), dtype=np.intp)  # longest span known to hold
    invalid = np.full(len(start), -1, dtype=np.intp)  # shortest known to fail; -1: none yet
    guess = np.full(len(start), 2, dtype=np.intp)  # the last span found: spans change slowly
    found = [boundaries]
    while True:
        room = end - start
        closed = (room > 0) & ((valid >= room) | ((invalid >= 0) & (invalid - valid <= 1)))
        if closed.any():
            reach = np.minimum(valid[closed], room[closed])
            start[closed] += reach
            found.append(start[closed].copy())
            guess[closed] = np.maximum(reach, 2)
            valid[closed], invalid[closed] = 1, -1
            continue
        active = np.flatnonzero(room > 0)
        if len(active) == 0:
            break
        first_try = valid[active] == 1
        trial = np.where(
            invalid[active] < 0,
            np.minimum(np.where(first_try, guess[active], 2 * valid[active]), room[active]),
            (valid[active] + invalid[active]) // 2,
        )
        holds = _spans_within(
            times, orientations, start[active], start[active] + trial, cos_half_tolerance
        )
        valid[active] = np.where(holds, trial, valid[active])
        invalid[active] = np.where(holds, invalid[active], trial)
    return np.unique(np.concatenate(found))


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
    # A 0.1 % margin, so that rounding in the test never lets the reported error exceed it.
    cos_half_tolerance = float(np.cos(0.5 * tolerance * (1.0 - 1e-3)))
    decimated = _decimate(times, orientations, cos_half_tolerance)
    boundaries = np.union1d(decimated[::_KEYS_PER_BLOCK], decimated[-1:])
    keys = _greedy_between(times, orientations, boundaries, cos_half_tolerance)
    # Two rounds (both parities) drop the block boundaries that can go; more find little.
    keys = _decimate(times, orientations, cos_half_tolerance, keys, rounds=2)
    if interpolation == "spline":
        keys = _refine_for_spline(times, orientations, keys, tolerance)
        return keys, float(interpolation_errors(times, orientations, keys, "spline").max())
    return keys, _max_slerp_error(times, orientations, keys)
