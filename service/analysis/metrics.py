"""The numbers of a recorded drag: per stroke and per drag, and the drag under every mapping.

Small pure functions over arrays, as the rotation core is. Each stroke is mapped as the
pipeline maps it (:func:`~service.rotation.stroke_rotation`), in view space and from the
identity, so a stroke's numbers do not depend on where earlier strokes left the object.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, Field

from ..motion import DragPath, plan_motion
from ..rotation import MODES, Mode, angle_between, stroke_rotation
from ..rotation.arcball import Constraint, ball_coordinates, constraint_axis, lift_to_ball
from ..rotation.quaternion import IDENTITY, Array, quaternion_multiply

__all__ = [
    "CLOSED_PX",
    "DragAnalysis",
    "ModeReplay",
    "StrokeAnalysis",
    "analyze_drag",
    "axis_spread",
    "replayed",
    "rim_crossings",
    "step_angles",
]

#: A stroke closes its loop when its release lies this close to its press, in pixels.
CLOSED_PX = 1.0

#: Where each mapping changes its rule, in ball radii: Shoemake and the sphere clamp to the
#: rim, Bell's sheet starts at 1/√2 (Holroyd's projection of it too).
_RIM = {"shoemake": 1.0, "sphere": 1.0, "bell": 1 / math.sqrt(2), "holroyd": 1 / math.sqrt(2)}


class StrokeAnalysis(BaseModel):
    """One stroke, press to release, under the drag's own mapping."""

    index: int
    samples: int
    duration_s: float
    path_px: float = Field(description="Cursor path length.")
    rotation_deg: float = Field(description="Rotation travelled: the sum of each step's angle.")
    net_rotation_deg: float = Field(description="Angle from the press orientation to release.")
    deg_per_px: float | None = Field(description="rotation_deg over path_px.")
    peak_speed_deg_s: float
    mean_speed_deg_s: float
    axis_spread_deg: float = Field(
        description="How far the instantaneous rotation axes wander: their RMS angle from "
        "the mean axis, each step weighted by its angle."
    )
    closed: bool = Field(description=f"Whether it ends within {CLOSED_PX:g} px of its press.")
    closed_loop_drift_rad: float | None = Field(
        description="For a closed stroke, the rotation it leaves behind (0 for Shoemake's "
        "path-independent mapping)."
    )
    rim_crossings: int = Field(description="Times the cursor crosses where the mapping changes.")
    constraint_axis: list[float] | None = Field(description="The axis chosen, in view space.")


class ModeReplay(BaseModel):
    """The whole drag replayed under one mapping."""

    mode: Mode
    final_orientation: list[float] = Field(description="[w, x, y, z] at the last sample.")
    angle_from_recorded_deg: float = Field(
        description="Angle between this final orientation and the recorded mapping's."
    )
    rotation_deg: float
    closed_loop_drift_rad: list[float | None] = Field(description="Per stroke, as above.")


class DragAnalysis(BaseModel):
    """A drag's numbers: its strokes, its totals, and its replay under every mapping."""

    mode: Mode
    strokes: list[StrokeAnalysis]
    duration_s: float
    path_px: float
    rotation_deg: float
    replays: list[ModeReplay]


def step_angles(orientations: Array) -> Array:
    """The angle of each step between consecutive orientations, shape (N − 1,), radians."""
    return angle_between(orientations[:-1], orientations[1:])


def axis_spread(orientations: Array) -> float:
    """The RMS angle (radians) between each step's rotation axis and their weighted mean.

    Parameters
    ----------
    orientations : ndarray, shape (N, 4)

    Returns
    -------
    float
        0 for a rotation about one fixed axis (a turntable, a constrained stroke).
    """
    if len(orientations) < 2:
        return 0.0
    # The step q_{k+1} q_k⁻¹ in the frame of the view: its vector part is sin(θ/2) · axis.
    w0, v0 = orientations[:-1, :1], -orientations[:-1, 1:]
    steps = quaternion_multiply(orientations[1:], np.concatenate([w0, v0], axis=-1))
    steps *= np.where(steps[:, :1] < 0.0, -1.0, 1.0)
    vectors = steps[:, 1:]
    lengths = np.linalg.norm(vectors, axis=-1)
    moving = lengths > 1e-12
    if not moving.any():
        return 0.0
    axes = vectors[moving] / lengths[moving, None]
    weights = lengths[moving]
    mean = np.sum(axes * weights[:, None], axis=0)
    if np.linalg.norm(mean) < 1e-12:
        return math.pi / 2
    mean /= np.linalg.norm(mean)
    angles = np.arccos(np.clip(axes @ mean, -1.0, 1.0))
    return float(np.sqrt(np.sum(weights * angles**2) / np.sum(weights)))


def rim_crossings(xy: Array, center: ArrayLike, radius: float, mode: Mode) -> int:
    """Times the cursor crosses the circle where ``mode``'s mapping changes its rule."""
    r = np.linalg.norm(ball_coordinates(xy, center, radius), axis=-1)
    outside = r > _RIM[mode]
    return int(np.count_nonzero(outside[1:] != outside[:-1]))


def _stroke(
    index: int, samples: Array, drag: DragPath, mode: Mode, constraint: Constraint
) -> StrokeAnalysis:
    ball = drag.resolved_ball()
    t, xy = samples[:, 0], samples[:, 1:]
    q = stroke_rotation(
        xy, center=ball.center, radius=ball.radius, mode=mode, constraint=constraint
    )
    steps = step_angles(q)
    dt = np.diff(t)
    speeds = np.degrees(steps[dt > 0] / dt[dt > 0])
    path = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=-1)))
    rotation = math.degrees(float(np.sum(steps)))
    closed = len(xy) > 1 and float(np.linalg.norm(xy[-1] - xy[0])) <= CLOSED_PX
    net = float(angle_between(q[0], q[-1]))
    press = lift_to_ball(ball_coordinates(xy[:1], ball.center, ball.radius), mode)[0]
    axis = constraint_axis(constraint, press, IDENTITY)
    duration = float(t[-1] - t[0])
    return StrokeAnalysis(
        index=index,
        samples=len(t),
        duration_s=duration,
        path_px=path,
        rotation_deg=rotation,
        net_rotation_deg=math.degrees(net),
        deg_per_px=rotation / path if path > 0 else None,
        peak_speed_deg_s=float(speeds.max()) if len(speeds) else 0.0,
        mean_speed_deg_s=rotation / duration if duration > 0 else 0.0,
        axis_spread_deg=math.degrees(axis_spread(q)),
        closed=closed,
        closed_loop_drift_rad=net if closed else None,
        rim_crossings=rim_crossings(xy, ball.center, ball.radius, mode),
        constraint_axis=None if axis is None else [float(c) for c in axis],
    )


def replayed(drag: DragPath, mode: Mode) -> tuple[Array, Array]:
    """The drag's world orientations at its samples under ``mode``, spins left out.

    Returns
    -------
    times : ndarray, shape (N,)
    orientations : ndarray, shape (N, 4)
    """
    strokes = [s.model_copy(update={"spin": None}) for s in drag.strokes]
    plan = plan_motion(drag.model_copy(update={"mode": mode, "strokes": strokes}))
    if not plan.pieces:  # no strokes: the object rests where it starts
        return np.zeros(1), plan.rest[None]
    times = np.concatenate([piece[0] for piece in plan.pieces])  # type: ignore[index]
    return times, np.concatenate([piece[1] for piece in plan.pieces])  # type: ignore[index]


def analyze_drag(drag: DragPath) -> DragAnalysis:
    """Measure a validated drag path, and replay it under every mapping.

    Returns
    -------
    DragAnalysis
        Its strokes under the recorded mapping; and for each mapping, the orientation the
        whole drag ends at (spins left out) and the drift each closed stroke leaves.
    """
    finals = {mode: replayed(drag, mode)[1][-1] for mode in MODES}
    strokes = {
        mode: [
            _stroke(i, s.samples_array(), drag, mode, s.constraint)
            for i, s in enumerate(drag.strokes)
        ]
        for mode in MODES
    }
    own = strokes[drag.mode]
    times = [t for s in drag.strokes for t in (s.samples[0][0], s.samples[-1][0])]
    return DragAnalysis(
        mode=drag.mode,
        strokes=own,
        duration_s=float(max(times) - min(times)) if times else 0.0,
        path_px=sum(s.path_px for s in own),
        rotation_deg=sum(s.rotation_deg for s in own),
        replays=[
            ModeReplay(
                mode=mode,
                final_orientation=[float(c) for c in finals[mode]],
                angle_from_recorded_deg=math.degrees(
                    float(angle_between(finals[mode], finals[drag.mode]))
                ),
                rotation_deg=sum(s.rotation_deg for s in strokes[mode]),
                closed_loop_drift_rad=[s.closed_loop_drift_rad for s in strokes[mode]],
            )
            for mode in MODES
        ],
    )
