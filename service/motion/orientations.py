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
    "MotionPlan",
    "SampledMotion",
    "SpinSpan",
    "plan_motion",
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

    def _step(self, tolerance: float) -> float:
        # Slerp over a step h of a motion decelerating at a deviates by a·h²/8 at most.
        return float(np.sqrt(8.0 * 0.1 * tolerance / self.deceleration))

    def sample_count(self, until: float, tolerance: float) -> float:
        """How many samples :meth:`sample_times` gives, in closed form (a float: it may be
        far beyond what could be sampled, even ``inf``)."""
        end = min(until, self.stop_time)
        return max(float(np.ceil((end - self.start_time) / self._step(tolerance))), 1.0)

    def sample_times(self, until: float, tolerance: float) -> Array:
        """Times fine enough that slerp between them stays within ``tolerance`` of the spin."""
        end = min(until, self.stop_time)
        count = int(self.sample_count(until, tolerance))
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


@dataclass(frozen=True)
class SpinSpan:
    """A spin after stroke ``stroke``, sampled until ``until`` (the next press, or its rest).

    Attributes
    ----------
    stroke : int
        Index of the stroke whose release started the spin.
    spin : _Spin
    until : float
        Seconds; ``inf`` for the last stroke's spin, which runs until it stops.
    """

    stroke: int
    spin: _Spin
    until: float

    @property
    def duration(self) -> float:
        """Seconds the spin is followed for."""
        return min(self.until, self.spin.stop_time) - self.spin.start_time

    def spin_samples(self, tolerance: float) -> float:
        """Samples the spin adds, in closed form."""
        return self.spin.sample_count(self.until, tolerance)


@dataclass(frozen=True)
class MotionPlan:
    """A drag path's motion with its strokes mapped and its spins not yet sampled.

    Mapping the strokes costs time in proportion to the samples the request holds; sampling
    a spin costs in proportion to its duration over its step, which a tiny deceleration
    makes unbounded. The plan prices the spins in closed form first (:attr:`sample_count`,
    :attr:`duration`), so a caller can refuse before :meth:`sample` does the work.

    Attributes
    ----------
    pieces : list
        In time order: ``(times, orientations)`` of a stroke, shapes (N,) and (N, 4), or a
        :class:`SpinSpan`.
    tolerance : float
        Radians; spins are sampled finely enough for slerp to follow them within a tenth of it.
    rest : ndarray, shape (4,)
        The orientation when there are no strokes.
    mode : str
        The drag's arcball mapping.
    """

    pieces: list[tuple[Array, Array] | SpinSpan]
    tolerance: float
    rest: Array
    mode: str

    @property
    def spins(self) -> list[SpinSpan]:
        return [piece for piece in self.pieces if isinstance(piece, SpinSpan)]

    def _count(self, piece: tuple[Array, Array] | SpinSpan) -> float:
        if isinstance(piece, SpinSpan):
            return piece.spin_samples(self.tolerance)
        return len(piece[0])

    @property
    def sample_count(self) -> float:
        """Samples :meth:`sample` would give, before equal times are merged (may be huge)."""
        return float(sum(self._count(piece) for piece in self.pieces))

    @property
    def duration(self) -> float:
        """Seconds from the first sample to the last, spins included (may be ``inf``)."""
        if not self.pieces:
            return 0.0
        first, last = self.pieces[0], self.pieces[-1]
        assert not isinstance(first, SpinSpan)
        end = (
            min(last.until, last.spin.stop_time)
            if isinstance(last, SpinSpan)
            else float(last[0][-1])
        )
        return end - float(first[0][0])

    def sample(self) -> SampledMotion:
        """The orientations at every sample and spin step."""
        if not self.pieces:
            return SampledMotion(times=np.zeros(1), orientations=self.rest[None].copy())
        pieces_t: list[Array] = []
        pieces_q: list[Array] = []
        for piece in self.pieces:
            if isinstance(piece, SpinSpan):
                t = piece.spin.sample_times(piece.until, self.tolerance)
                pieces_t.append(t)
                pieces_q.append(piece.spin.at(t))
            else:
                pieces_t.append(piece[0])
                pieces_q.append(piece[1])
        times, orientations = _keep_last_of_equal_times(
            np.concatenate(pieces_t), np.concatenate(pieces_q)
        )
        return SampledMotion(
            times=times - times[0], orientations=make_sign_continuous(orientations)
        )


def plan_motion(drag: DragPath, *, tolerance: float = np.radians(0.05)) -> MotionPlan:
    """Map every stroke of a validated drag path to world-space orientations; plan the spins.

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
    MotionPlan
    """
    view = np.asarray(drag.view_orientation, dtype=np.float64)
    view_inverse = quaternion_conjugate(view)
    through_default = bool(np.array_equal(view, IDENTITY))
    ball = drag.resolved_ball()
    orientation = np.asarray(drag.initial_orientation, dtype=np.float64)
    pieces: list[tuple[Array, Array] | SpinSpan] = []
    spin: _Spin | None = None
    for index, stroke in enumerate(drag.strokes):
        samples = stroke.samples_array()
        t, xy = samples[:, 0], samples[:, 1:]
        if spin is not None:  # the press catches a spinning object where it is
            pieces.append(SpinSpan(index - 1, spin, float(t[0])))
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
        pieces.append((t, q))
        orientation = q[-1]
        spin = spin_after_release(t, xy, q, stroke)
    if spin is not None:
        pieces.append(SpinSpan(len(drag.strokes) - 1, spin, np.inf))
    return MotionPlan(pieces=pieces, tolerance=tolerance, rest=orientation, mode=drag.mode)


def sample_orientations(drag: DragPath, *, tolerance: float = np.radians(0.05)) -> SampledMotion:
    """World-space orientation at every sample of a validated drag path (see :func:`plan_motion`).

    Parameters
    ----------
    drag : DragPath
    tolerance : float
        Radians.

    Returns
    -------
    SampledMotion
    """
    return plan_motion(drag, tolerance=tolerance).sample()
