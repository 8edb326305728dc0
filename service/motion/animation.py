"""Animations: reduced orientation keyframes and the frames sampled from them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from ..rotation import (
    IDENTITY,
    INTERPOLATIONS,
    Interpolation,
    angle_between,
    frame_times,
    quaternion_from_axis_angle,
    quaternion_multiply,
    quaternion_normalize,
    sample_keyframes,
    slerp,
)
from ..rotation.quaternion import Array
from .dragpath import DragPath
from .orientations import MotionPlan, SampledMotion, plan_motion
from .reduction import reduce_keyframes

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_TOLERANCE_DEG",
    "MAX_FPS",
    "MAX_KEY_STEP_DEG",
    "MAX_TOLERANCE_DEG",
    "MIN_FPS",
    "MIN_TOLERANCE_DEG",
    "Animation",
    "animation_from_drag",
    "animation_from_plan",
    "split_wide_steps",
    "turntable_animation",
]

DEFAULT_FPS = 24.0
DEFAULT_TOLERANCE_DEG = 0.05
#: The range of frame rates: one frame in a thousand seconds to 240 a second.
MIN_FPS, MAX_FPS = 1e-3, 240.0
#: The range of tolerances: a microdegree (finer is below float precision for slerp) to 90°.
MIN_TOLERANCE_DEG, MAX_TOLERANCE_DEG = 1e-6, 90.0
#: Consecutive keys of a turntable are at most this far apart, well short of the 180° at
#: which slerp (ours and USD's) would take the other way round.
MAX_KEY_STEP_DEG = 120.0


@dataclass(frozen=True)
class Animation:
    """Orientation keyframes, how they were made, and the frames they give at ``fps``.

    Attributes
    ----------
    key_times : ndarray, shape (K,)
        Seconds, strictly increasing, from 0.
    key_orientations : ndarray, shape (K, 4)
        World-space unit quaternions, sign-continuous.
    fps : float
    interpolation : {"slerp", "spline"}
    duration : float
        Seconds; the last frame is ``floor(duration · fps)``.
    max_error : float
        Radians: the largest angle between a source sample and the interpolated keys.
    tolerance : float
        Radians: the bound the reduction was asked to keep.
    mode : str
        The arcball mapping of the drag, or ``"turntable"``.
    samples : SampledMotion or None
        The orientations before reduction, where there were any.
    """

    key_times: Array
    key_orientations: Array
    fps: float
    interpolation: Interpolation
    duration: float
    max_error: float
    tolerance: float
    mode: str
    samples: SampledMotion | None = field(default=None, repr=False)

    @cached_property
    def frame_times(self) -> Array:
        """Frame ``i`` at ``i / fps``, shape (F,)."""
        return frame_times(self.duration, self.fps)

    @cached_property
    def frame_orientations(self) -> Array:
        """Orientation at every frame, from the keys alone, shape (F, 4)."""
        return self.orientations_at(self.frame_times)

    def orientations_at(self, times: ArrayLike) -> Array:
        """Orientations interpolated from the keys at any times (seconds), shape (M, 4)."""
        return sample_keyframes(self.key_times, self.key_orientations, times, self.interpolation)


def _check_settings(fps: float, tolerance_deg: float, interpolation: str) -> None:
    if not MIN_FPS <= fps <= MAX_FPS:
        raise ValueError(f"fps must be between {MIN_FPS:g} and {MAX_FPS:g}, got {fps}")
    if not MIN_TOLERANCE_DEG <= tolerance_deg <= MAX_TOLERANCE_DEG:
        raise ValueError(
            f"tolerance_deg must be between {MIN_TOLERANCE_DEG:g} and {MAX_TOLERANCE_DEG:g}, "
            f"got {tolerance_deg}"
        )
    if interpolation not in INTERPOLATIONS:
        raise ValueError(
            f"unknown interpolation {interpolation!r}: use one of {', '.join(INTERPOLATIONS)}"
        )


def animation_from_drag(
    drag: DragPath,
    *,
    fps: float = DEFAULT_FPS,
    tolerance_deg: float = DEFAULT_TOLERANCE_DEG,
    interpolation: Interpolation = "slerp",
) -> Animation:
    """Keyframes of a validated drag path: orientations at every sample, then reduced.

    Parameters
    ----------
    drag : DragPath
    fps : float
        Frames per second of the frames the animation gives.
    tolerance_deg : float
        Every sample is reproduced by the keys within this angle.
    interpolation : {"slerp", "spline"}

    Returns
    -------
    Animation
    """
    _check_settings(fps, tolerance_deg, interpolation)
    plan = plan_motion(drag, tolerance=math.radians(tolerance_deg))
    return animation_from_plan(plan, fps=fps, interpolation=interpolation)


def animation_from_plan(
    plan: MotionPlan, *, fps: float = DEFAULT_FPS, interpolation: Interpolation = "slerp"
) -> Animation:
    """Keyframes of a planned motion (one priced already), reduced within its tolerance.

    Parameters
    ----------
    plan : MotionPlan
        From :func:`~service.motion.orientations.plan_motion`.
    fps : float
    interpolation : {"slerp", "spline"}

    Returns
    -------
    Animation
    """
    _check_settings(fps, math.degrees(plan.tolerance), interpolation)
    motion = plan.sample()
    keys, max_error = reduce_keyframes(
        motion.times, motion.orientations, plan.tolerance, interpolation
    )
    return Animation(
        key_times=motion.times[keys],
        key_orientations=motion.orientations[keys],
        fps=fps,
        interpolation=interpolation,
        duration=motion.duration,
        max_error=max_error,
        tolerance=plan.tolerance,
        mode=plan.mode,
        samples=motion,
    )


def turntable_animation(
    *,
    frames: int = 48,
    axis: ArrayLike = (0.0, 1.0, 0.0),
    degrees: float = 360.0,
    fps: float = DEFAULT_FPS,
    initial_orientation: ArrayLike = IDENTITY,
) -> Animation:
    """A constant-speed turn about a world axis, ``frames`` frames long.

    Frame ``i`` is turned by ``degrees · i / frames``, so a full turn loops without repeating
    its first frame. Keys are spaced at most :data:`MAX_KEY_STEP_DEG` apart; slerp between
    them is the constant-speed turn itself, so the keys are exact.

    Parameters
    ----------
    frames : int
        ≥ 1.
    axis : array_like, shape (3,)
        World axis, any non-zero length.
    degrees : float
        Total turn over ``frames`` frames; negative turns the other way.
    fps : float
    initial_orientation : array_like, shape (4,)

    Returns
    -------
    Animation
    """
    _check_settings(fps, DEFAULT_TOLERANCE_DEG, "slerp")
    if not (isinstance(frames, int) and frames >= 1):
        raise ValueError(f"frames must be a positive whole number, got {frames}")
    if not math.isfinite(degrees):
        raise ValueError(f"degrees must be finite, got {degrees}")
    duration = (frames - 1) / fps
    swept = degrees * (frames - 1) / frames
    count = max(math.ceil(abs(swept) / MAX_KEY_STEP_DEG), 1) + 1
    key_times = np.linspace(0.0, duration, count) if frames > 1 else np.zeros(1)
    angles = np.radians(np.linspace(0.0, swept, len(key_times)))
    start = quaternion_normalize(np.asarray(initial_orientation, dtype=np.float64))
    keys = quaternion_multiply(
        quaternion_from_axis_angle(np.asarray(axis, dtype=np.float64), angles), start
    )
    return Animation(
        key_times=key_times,
        key_orientations=keys,
        fps=fps,
        interpolation="slerp",
        duration=duration,
        max_error=0.0,
        tolerance=math.radians(DEFAULT_TOLERANCE_DEG),
        mode="turntable",
    )


def split_wide_steps(
    times: Array, orientations: Array, max_step_deg: float = MAX_KEY_STEP_DEG
) -> tuple[Array, Array]:
    """Insert slerp midpoints until consecutive keys are at most ``max_step_deg`` apart.

    Both slerps take the short way, so this does not change the motion; it keeps every pair
    of samples far from 180°, where float rounding could send another slerp (USD's
    ``GfSlerp``, on single-precision quaternions) the other way round.

    Parameters
    ----------
    times : ndarray, shape (K,)
    orientations : ndarray, shape (K, 4)

    Returns
    -------
    times : ndarray, shape (K',)
    orientations : ndarray, shape (K', 4)
    """
    limit = math.radians(max_step_deg)
    while len(times) > 1:
        steps = angle_between(orientations[:-1], orientations[1:])
        wide = np.flatnonzero(steps > limit)
        if len(wide) == 0:
            break
        mid_t = 0.5 * (times[wide] + times[wide + 1])
        mid_q = slerp(orientations[wide], orientations[wide + 1], 0.5)
        times = np.insert(times, wide + 1, mid_t)
        orientations = np.insert(orientations, wide + 1, mid_q, axis=0)
    return times, orientations
