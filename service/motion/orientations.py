"""A drag path's world-space orientation at every sample, strokes chained, spin included."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..rotation import (
    IDENTITY,
    axis_angle_from_quaternion,
    make_sign_continuous,
    quaternion_conjugate,
    quaternion_from_axis_angle,
    quaternion_multiply,
    stroke_rotation,
)
from ..rotation.quaternion import Array
from .dragpath import DragPath, Stroke

__all__ = [
    "RELEASE_WINDOW_S",
    "VELOCITY_WINDOW_S",
    "SampledMotion",
    "sample_orientations",
    "spin_after_release",
]

#: A stroke released more than this long after its last motion does not spin.
RELEASE_WINDOW_S = 0.100
#: The release velocity is measured over this much of the stroke's end.
VELOCITY_WINDOW_S = 0.050


@dataclass(frozen=True)
class SampledMotion:
    """Orientation at every instant the drag path tells of, before any reduction.

    Attributes
    ----------
    times : ndarray, shape (N,)
        Seconds from the first sample, strictly increasing (samples that share a time keep
        the last one: at one instant the object has one orientation).
    orientations : ndarray, shape (N, 4)
        World-space unit quaternions, sign-continuous.
    """

    times: Array
    orientations: Array

    @property
    def duration(self) -> float:
        """Seconds from the first sample to the last."""
        return float(self.times[-1] - self.times[0])


@dataclass(frozen=True)
class _Spin:
    """Turning at ``speed`` rad/s about a world ``axis`` from ``start``, slowing to rest."""

    start_time: float
    start: Array
    axis: Array
    speed: float
    deceleration: float

    @property
    def stop_time(self) -> float:
        return self.start_time + self.speed / self.deceleration

    def at(self, times: Array) -> Array:
        elapsed = np.clip(times - self.start_time, 0.0, self.speed / self.deceleration)
        angle = self.speed * elapsed - 0.5 * self.deceleration * elapsed**2
        return quaternion_multiply(quaternion_from_axis_angle(self.axis, angle), self.start)

    def sample_times(self, until: float, tolerance: float) -> Array:
        """Times fine enough that slerp between them stays within ``tolerance`` of the spin."""
        end = min(until, self.stop_time)
        # Slerp over a step h of a motion decelerating at a deviates by a·h²/8 at most.
        step = np.sqrt(8.0 * 0.1 * tolerance / self.deceleration)
        count = max(int(np.ceil((end - self.start_time) / step)), 1)
        return np.asarray(np.linspace(self.start_time, end, count + 1)[1:])


def spin_after_release(
    times: Array, xy: Array, orientations: Array, stroke: Stroke
) -> _Spin | None:
    """The spin a stroke leaves behind, or None when it has no spin or was released at rest.

    Parameters
    ----------
    times : ndarray, shape (N,)
    xy : ndarray, shape (N, 2)
    orientations : ndarray, shape (N, 4)
        World-space orientation at each sample of the stroke.
    stroke : Stroke
    """
    if stroke.spin is None or len(times) < 2:
        return None
    moved = np.flatnonzero(np.any(xy[1:] != xy[:-1], axis=1)) + 1
    if len(moved) == 0 or times[-1] - times[moved[-1]] > RELEASE_WINDOW_S:
        return None
    last = int(moved[-1])
    earlier = np.flatnonzero(times[:last] < times[last] - 1e-9)
    if len(earlier) == 0:
        return None
    window_start = np.flatnonzero(times[earlier] >= times[last] - VELOCITY_WINDOW_S)
    first = int(earlier[window_start[0]] if len(window_start) else earlier[-1])
    step = quaternion_multiply(orientations[last], quaternion_conjugate(orientations[first]))
    axis, angle = axis_angle_from_quaternion(step)
    speed = float(angle) / float(times[last] - times[first])
    if speed <= 0.0:
        return None
    return _Spin(
        start_time=float(times[-1]),
        start=orientations[-1],
        axis=axis,
        speed=speed,
        deceleration=np.radians(stroke.spin.deceleration_deg_s2),
    )


def _keep_last_of_equal_times(times: Array, orientations: Array) -> tuple[Array, Array]:
    last = np.concatenate([times[1:] != times[:-1], [True]])
    return times[last], orientations[last]


def sample_orientations(drag: DragPath, *, tolerance: float = np.radians(0.05)) -> SampledMotion:
    """World-space orientation at every sample of a validated drag path.

    Each stroke starts from the orientation the object had at its press (where the last
    stroke, or its spin, left it); between strokes the object holds still. A view-space drag
    ``q`` becomes ``c q c⁻¹`` in world space, ``c`` the drag's ``view_orientation``.

    Parameters
    ----------
    drag : DragPath
    tolerance : float
        Radians; spins are sampled finely enough for slerp to follow them within a tenth
        of it.

    Returns
    -------
    SampledMotion
    """
    view = np.asarray(drag.view_orientation, dtype=np.float64)
    view_inverse = quaternion_conjugate(view)
    through_default = bool(np.array_equal(view, IDENTITY))
    ball = drag.resolved_ball()
    orientation = np.asarray(drag.initial_orientation, dtype=np.float64)
    pieces_t: list[Array] = []
    pieces_q: list[Array] = []
    spin: _Spin | None = None
    for stroke in drag.strokes:
        samples = stroke.samples_array()
        t, xy = samples[:, 0], samples[:, 1:]
        if spin is not None:  # the press catches a spinning object where it is
            spin_t = spin.sample_times(until=float(t[0]), tolerance=tolerance)
            pieces_t.append(spin_t)
            pieces_q.append(spin.at(spin_t))
            orientation = spin.at(np.array([t[0]]))[0]
        body_in_view = quaternion_multiply(view_inverse, orientation)
        drag_view = stroke_rotation(
            xy,
            center=ball.center,
            radius=ball.radius,
            mode=drag.mode,
            constraint=stroke.constraint,
            body_orientation=body_in_view,
        )
        # c q c⁻¹; the default camera is the identity, and 100 000 samples need not learn it.
        drag_world = (
            drag_view
            if through_default
            else quaternion_multiply(quaternion_multiply(view, drag_view), view_inverse)
        )
        q = quaternion_multiply(drag_world, orientation)
        pieces_t.append(t)
        pieces_q.append(q)
        orientation = q[-1]
        spin = spin_after_release(t, xy, q, stroke)
    if spin is not None:
        spin_t = spin.sample_times(until=np.inf, tolerance=tolerance)
        pieces_t.append(spin_t)
        pieces_q.append(spin.at(spin_t))
    if not pieces_t:
        return SampledMotion(times=np.zeros(1), orientations=orientation[None].copy())
    times, orientations = _keep_last_of_equal_times(
        np.concatenate(pieces_t), np.concatenate(pieces_q)
    )
    return SampledMotion(times=times - times[0], orientations=make_sign_continuous(orientations))
