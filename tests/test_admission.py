"""Admission: the closed-form price of a request agrees with the work it would do, and refuses
what is over a limit before doing it."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from service.jobs.admission import (
    AdmissionError,
    CapacityError,
    Limits,
    admit_drag,
    admit_job,
    check_capacity,
    frames_for,
)
from service.jobs.models import JobCreate, RenderSettings
from service.motion import animation_from_plan, parse_drag_path, plan_motion

EXAMPLES = Path(__file__).parents[1] / "examples"
VIEWPORT = {"width": 800, "height": 600}


def flick(deceleration: float, t0: float = 0.0, then: list[list[float]] | None = None) -> Any:
    samples = [[t0 + 0.1 * i / 12, 380 + 80 * i / 12, 300] for i in range(13)]
    strokes: list[dict[str, Any]] = [
        {"samples": samples, "spin": {"deceleration_deg_s2": deceleration}}
    ]
    if then:
        strokes.append({"samples": then})
    return {"viewport": VIEWPORT, "strokes": strokes}


@settings(max_examples=40, deadline=None)
@given(
    deceleration=st.floats(min_value=5.0, max_value=5000.0),
    tolerance_deg=st.floats(min_value=0.01, max_value=2.0),
    caught_at=st.one_of(st.none(), st.floats(min_value=0.11, max_value=3.0)),
)
def test_the_closed_form_price_is_the_sampled_motion(
    deceleration: float, tolerance_deg: float, caught_at: float | None
) -> None:
    then = None if caught_at is None else [[caught_at, 400, 300], [caught_at + 0.2, 400, 300]]
    plan = plan_motion(
        parse_drag_path(flick(deceleration, then=then)), tolerance=math.radians(tolerance_deg)
    )
    motion = plan.sample()
    # Samples before equal times merge: every stroke sample and every spin step.
    assert plan.sample_count >= len(motion.times) >= plan.sample_count - len(plan.pieces)
    assert plan.duration == pytest.approx(motion.duration, abs=1e-12)
    animation = animation_from_plan(plan, fps=24.0)
    assert frames_for(plan.duration, 24.0) == len(animation.frame_times)


def test_a_tiny_deceleration_is_refused_by_its_field_before_any_sampling() -> None:
    began = time.perf_counter()
    with pytest.raises(AdmissionError) as info:
        admit_drag(flick(1e-12), fps=24, tolerance_deg=0.05, limits=Limits(), prefix="drag")
    assert time.perf_counter() - began < 0.5
    path, message = info.value.problems[0]
    assert path == "drag.strokes[0].spin.deceleration_deg_s2"
    assert "a spin of" in message and "frames" in message and "2000" in message


def test_a_drag_of_ten_million_seconds_is_refused_by_its_frames() -> None:
    drag = {"viewport": VIEWPORT, "strokes": [{"samples": [[0, 400, 300], [1e7, 410, 300]]}]}
    with pytest.raises(AdmissionError) as info:
        admit_drag(drag, fps=240, tolerance_deg=0.05, limits=Limits(max_duration_s=1e9))
    path, message = info.value.problems[0]
    assert path == "strokes" and "2.4e+09 frames" in message and "2000" in message
    with pytest.raises(AdmissionError, match="lasts 1e\\+07 s; the limit is 3600 s"):
        admit_drag(drag, fps=24, tolerance_deg=0.05, limits=Limits())


def test_a_fine_tolerance_is_priced_by_its_samples() -> None:
    with pytest.raises(AdmissionError) as info:
        admit_drag(flick(0.3), fps=0.5, tolerance_deg=1e-6, limits=Limits())
    assert "samples; the limit is 400000" in info.value.problems[0][1]


def test_fps_and_the_sample_limit_come_from_the_limits_object() -> None:
    drag = json.loads((EXAMPLES / "flick-spin.json").read_text())
    with pytest.raises(AdmissionError, match=r"animation\.fps: 100 fps, more than the limit of 60"):
        admit_drag(
            drag, fps=100, tolerance_deg=0.05, limits=Limits(max_fps=60), fps_path="animation.fps"
        )
    with pytest.raises(AdmissionError, match="more than the limit of 5"):
        admit_drag(drag, fps=24, tolerance_deg=0.05, limits=Limits(max_samples=5))
    plan, cost = admit_drag(drag, fps=24, tolerance_deg=0.05, limits=Limits())
    assert cost.frames == 22 and cost.samples == plan.sample_count


def test_a_job_is_priced_by_its_frames_pixels_and_samples() -> None:
    drag = json.loads((EXAMPLES / "flick-spin.json").read_text())
    job = JobCreate.model_validate(
        {"drag": drag, "scene": "die", "render": {"width": 64, "height": 32, "spp": 4}}
    )
    cost = admit_job(job, Limits())
    assert (cost.frames, cost.pixels, cost.spp, cost.budget) == (22, 2048, 4, 22 * 2048 * 4)
    with pytest.raises(AdmissionError, match="budget of 100000"):
        admit_job(job, Limits(max_budget=100_000))
    with pytest.raises(AdmissionError) as info:
        admit_job(job.model_copy(update={"scene": "teapot"}), Limits())
    assert info.value.problems[0][0] == "scene"
    # What the sampler takes is what is priced: 50 orthogonal samples are 11².
    rounded = job.model_copy(update={"render": RenderSettings(spp=50, sampler="orthogonal")})
    assert admit_job(rounded, Limits()).spp == 121
    compared = job.model_copy(update={"compare_modes": True})  # 4 mappings × 8 thumbnails more
    assert admit_job(compared, Limits()).budget > cost.budget


def test_capacity() -> None:
    limits = Limits(max_queued=2, max_store_bytes=100)
    check_capacity(queued=1, adding=1, store_bytes=99, limits=limits)
    for kwargs, status in (
        ({"queued": 2, "adding": 1, "store_bytes": 0}, 503),
        ({"queued": 0, "adding": 1, "store_bytes": 100}, 507),
        ({"queued": 0, "adding": 1, "store_bytes": 0, "stopping": True}, 503),
    ):
        with pytest.raises(CapacityError) as info:
            check_capacity(limits=limits, **kwargs)  # type: ignore[arg-type]
        assert info.value.status == status
    # More at once than the queue can ever hold: waiting cannot help, so it is no 503.
    with pytest.raises(AdmissionError, match=r"3 jobs at once can never be queued.*\(max_queued\)"):
        check_capacity(queued=0, adding=3, store_bytes=0, limits=limits)


def test_frames_for_is_floor_plus_one_and_survives_overflow() -> None:
    assert frames_for(0.0, 24) == 1 and frames_for(1.0, 24) == 25 and frames_for(0.999, 24) == 24
    assert frames_for(1e308, 1e10) == math.inf
    assert np.isfinite(frames_for(1e12, 240))
