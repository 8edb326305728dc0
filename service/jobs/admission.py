"""Admission: what a request will cost, priced from the request alone, before any work.

Every route that does work (``/v1/keyframes``, ``/v1/jobs``, ``/v1/batches``), the runner and
the command line hold requests to one :class:`Limits` object through these functions, so
nothing accepted can fail later for a limit. The prices are closed forms: a spin's duration
is ``ω / a``, its samples that duration over its sampling step, the frames
``floor(duration · fps) + 1`` and the render budget pixels × spp × frames. Mapping the strokes
is the only work done before the price is known, and it is bounded by ``max_samples``.

Knows no HTTP: a refusal is an :class:`AdmissionError` naming each field in the words of the
request (``drag.strokes[2].spin.deceleration_deg_s2``), which the API turns into a 422.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..motion import (
    MAX_FPS,
    MAX_TOLERANCE_DEG,
    MIN_FPS,
    MIN_TOLERANCE_DEG,
    DragPath,
    DragPathError,
    MotionPlan,
    parse_drag_path,
    plan_motion,
)
from ..rotation import MODES, frames_for
from .limits import Limits

if TYPE_CHECKING:
    from .models import JobCreate

__all__ = [
    "AdmissionError",
    "CapacityError",
    "JobCost",
    "Limits",
    "MotionCost",
    "admit_drag",
    "admit_job",
    "admit_job_drag",
    "check_capacity",
    "frames_for",
    "price_motion",
]


class AdmissionError(ValueError):
    """A request refused before any work, with each problem and where it is.

    Attributes
    ----------
    problems : list of (str, str)
        ``(path, message)`` pairs, the path in the request's words.
    """

    def __init__(self, problems: Sequence[tuple[str, str]]) -> None:
        self.problems = list(problems)
        super().__init__("; ".join(f"{p}: {m}" if p else m for p, m in self.problems[:3]))


class CapacityError(RuntimeError):
    """The service cannot take the work now (``status`` 503) or has no room for it (507)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class MotionCost:
    """What a drag's motion costs: samples (spins included), seconds and frames at ``fps``."""

    samples: float
    duration_s: float
    frames: int


@dataclass(frozen=True)
class JobCost:
    """What a render job costs."""

    frames: int
    pixels: int
    spp: int
    #: Pixel samples of the frames rendered besides the job's own (``compare_modes``).
    extra: int = 0

    @property
    def budget(self) -> int:
        """Pixels × spp × frames, and the extra frames' pixel samples."""
        return self.pixels * self.spp * self.frames + self.extra


def _join(prefix: str, path: str) -> str:
    return f"{prefix}.{path}" if prefix and path else (path or prefix)


def price_motion(plan: MotionPlan, fps: float, limits: Limits, prefix: str = "") -> MotionCost:
    """Price a planned motion and refuse it when over a limit, naming the field at fault.

    A spin that breaks a limit on its own is blamed on its deceleration; otherwise the
    strokes are. Raises :class:`AdmissionError`.
    """
    tolerance_deg = math.degrees(plan.tolerance)
    for span in plan.spins:
        field = _join(prefix, f"strokes[{span.stroke}].spin.deceleration_deg_s2")
        frames = frames_for(span.duration, fps)
        samples = span.spin_samples(plan.tolerance)
        if span.duration > limits.max_duration_s or frames > limits.max_frames:
            raise AdmissionError(
                [
                    (
                        field,
                        f"a spin of {span.duration:.3g} s at {fps:g} fps would give {frames:.3g} "
                        f"frames; the limits are {limits.max_frames} frames and "
                        f"{limits.max_duration_s:g} s",
                    )
                ]
            )
        if samples > limits.max_motion_samples:
            raise AdmissionError(
                [
                    (
                        field,
                        f"a spin of {span.duration:.3g} s followed within {tolerance_deg:g}° "
                        f"would give {samples:.3g} samples; the limit is {limits.max_motion_samples}",
                    )
                ]
            )
    duration = plan.duration
    frames = frames_for(duration, fps)
    samples = plan.sample_count
    strokes = _join(prefix, "strokes")
    if duration > limits.max_duration_s:
        message = f"the motion lasts {duration:.3g} s; the limit is {limits.max_duration_s:g} s"
        raise AdmissionError([(strokes, message)])
    if frames > limits.max_frames:
        message = (
            f"{duration:.3g} s at {fps:g} fps would give {frames:.3g} frames; "
            f"the limit is {limits.max_frames}"
        )
        raise AdmissionError([(strokes, message)])
    if samples > limits.max_motion_samples:
        message = f"{samples:.3g} samples with the spins; the limit is {limits.max_motion_samples}"
        raise AdmissionError([(strokes, message)])
    return MotionCost(samples=samples, duration_s=duration, frames=int(frames))


def _check_fps(fps: float, limits: Limits, path: str) -> None:
    if not MIN_FPS <= fps <= MAX_FPS:
        raise AdmissionError([(path, f"{fps:g} fps: use {MIN_FPS:g} to {MAX_FPS:g}")])
    if fps > limits.max_fps:
        raise AdmissionError([(path, f"{fps:g} fps, more than the limit of {limits.max_fps:g}")])


def admit_drag(
    data: str | bytes | dict[str, Any] | DragPath,
    *,
    fps: float,
    tolerance_deg: float,
    limits: Limits,
    prefix: str = "",
    fps_path: str = "fps",
    tolerance_path: str = "tolerance_deg",
) -> tuple[MotionPlan, MotionCost]:
    """Validate and price a drag path (JSON text or decoded); its plan is kept for the work
    that follows.

    Raises
    ------
    AdmissionError
        For a bad drag path (every problem, by its path under ``prefix``) or a limit.
    """
    _check_fps(fps, limits, fps_path)
    if not MIN_TOLERANCE_DEG <= tolerance_deg <= MAX_TOLERANCE_DEG:
        message = f"{tolerance_deg:g}°: use {MIN_TOLERANCE_DEG:g}° to {MAX_TOLERANCE_DEG:g}°"
        raise AdmissionError([(tolerance_path, message)])
    try:
        drag = parse_drag_path(data, max_samples=limits.max_samples)
    except DragPathError as exc:
        raise AdmissionError([(_join(prefix, p), m) for p, m in exc.problems]) from None
    plan = plan_motion(drag, tolerance=math.radians(tolerance_deg))
    return plan, price_motion(plan, fps, limits, prefix)


def admit_job_drag(request: JobCreate, limits: Limits) -> tuple[MotionPlan, MotionCost]:
    """A drag job's motion, validated and priced, its fields named as the job names them."""
    assert request.drag is not None
    settings = request.animation
    return admit_drag(
        request.drag,
        fps=settings.fps,
        tolerance_deg=settings.tolerance_deg,
        limits=limits,
        prefix="drag",
        fps_path="animation.fps",
        tolerance_path="animation.tolerance_deg",
    )


def admit_job(request: JobCreate, limits: Limits) -> JobCost:
    """Price a render job and refuse it when it cannot run or would run too long.

    Raises
    ------
    AdmissionError
    """
    # Here, not at the top: pricing a drag on the command line needs none of them.
    from ..analysis.compare import comparison_frames, comparison_options
    from ..render import samples_taken
    from ..usd import shipped_scenes
    from .assets import asset_id_of

    scenes = shipped_scenes()
    # An upload's name is checked against its owner's assets where the owner is known.
    if asset_id_of(request.scene) is None and request.scene not in scenes:
        message = f"unknown scene {request.scene!r}: use one of {', '.join(scenes)}"
        raise AdmissionError([("scene", message)])
    if request.drag is not None:
        frames = admit_job_drag(request, limits)[1].frames
    else:
        _check_fps(request.animation.fps, limits, "animation.fps")
        if request.turntable is not None:
            field, frames = "turntable.frames", request.turntable.frames
        elif request.orbit is not None:
            field, frames = "orbit.views", request.orbit.views
        else:
            field, frames = "views", len(request.given_views())
        if frames > limits.max_frames:
            message = f"{frames} frames, more than the limit of {limits.max_frames}"
            raise AdmissionError([(field, message)])
    render = request.render
    spp = samples_taken(render.spp, render.sampler)
    extra = 0
    if request.compare_modes:
        if request.drag is None:
            message = "only a drag has mappings to compare: leave it out of other jobs"
            raise AdmissionError([("compare_modes", message)])
        small = comparison_options(request.render_options())
        extra = len(MODES) * len(comparison_frames(frames)) * small.width * small.height * spp
    cost = JobCost(frames=frames, pixels=render.width * render.height, spp=spp, extra=extra)
    checks = [
        (
            cost.pixels <= limits.max_pixels,
            "render",
            f"{render.width}×{render.height} pixels, more than {limits.max_pixels}",
        ),
        (
            cost.spp <= limits.max_spp,
            "render.spp",
            f"{spp} spp, more than the limit of {limits.max_spp}",
        ),
        (
            cost.budget <= limits.max_budget,
            "render",
            f"pixels × spp × frames = {cost.budget}, more than the budget of {limits.max_budget}",
        ),
    ]
    for ok, path, message in checks:
        if not ok:
            raise AdmissionError([(path, message)])
    return cost


def check_capacity(
    *, queued: int, adding: int, store_bytes: int, limits: Limits, stopping: bool = False
) -> None:
    """Refuse new jobs while the service stops, its queue is full or its store is.

    Raises
    ------
    CapacityError
    AdmissionError
        For more jobs at once than the queue can ever hold (422: asking again cannot help).
    """
    if adding > limits.max_queued:
        raise AdmissionError(
            [
                (
                    "",
                    f"{adding} jobs at once can never be queued: the queue holds at most "
                    f"{limits.max_queued} (max_queued); send fewer",
                )
            ]
        )
    if stopping:
        raise CapacityError(503, "the service is stopping; try again once it is back")
    if queued + adding > limits.max_queued:
        raise CapacityError(
            503,
            f"the queue is full ({queued} of {limits.max_queued} jobs waiting, {adding} more "
            "asked for); try again later",
        )
    if limits.max_store_bytes is not None and store_bytes >= limits.max_store_bytes:
        raise CapacityError(
            507,
            f"the frame store holds {store_bytes} bytes, at its limit of "
            f"{limits.max_store_bytes}; delete finished jobs (DELETE /v1/jobs/ID) to make room",
        )
