"""Drag paths → orientations → reduced keyframes → frames."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks import baseline
from service.motion import (
    animation_document,
    animation_from_drag,
    interpolation_errors,
    parse_drag_path,
    reduce_keyframes,
    sample_orientations,
    turntable_animation,
)
from service.rotation import (
    IDENTITY,
    angle_between,
    axis_angle_from_quaternion,
    quaternion_conjugate,
    quaternion_from_axis_angle,
    quaternion_multiply,
    rotate_vectors,
    sample_keyframes,
    stroke_rotation,
)

EXAMPLES = sorted((Path(__file__).parents[1] / "examples").glob("*.json"))
VIEWPORT = {"width": 800, "height": 600}


def drag(strokes: list[dict[str, Any]], **extra: Any) -> Any:
    return parse_drag_path({"viewport": VIEWPORT, "strokes": strokes, **extra})


def line(
    t0: float, t1: float, a: tuple[float, float], b: tuple[float, float], n: int = 40
) -> list[list[float]]:
    s = np.linspace(0, 1, n)
    return [[t0 + (t1 - t0) * u, a[0] + (b[0] - a[0]) * u, a[1] + (b[1] - a[1]) * u] for u in s]


@pytest.mark.parametrize("mode", ["shoemake", "sphere"])
def test_orientations_equal_the_per_sample_loop(mode: str) -> None:
    strokes = [
        {"samples": line(0.0, 0.5, (300, 320), (560, 200))},
        {"samples": line(0.9, 1.4, (420, 420), (380, 120))},
    ]
    start = tuple(quaternion_from_axis_angle([1, 0, 1], 0.4).tolist())
    motion = sample_orientations(drag(strokes, mode=mode, initial_orientation=start))
    expected, q = [], start
    for stroke in strokes:
        stroke_q = baseline.stroke_orientations(stroke["samples"], (400, 300), 300, mode, q)  # type: ignore[arg-type]
        expected += stroke_q
        q = stroke_q[-1]
    assert np.all(angle_between(motion.orientations, np.array(expected)) < 1e-12)
    assert np.all(np.sum(motion.orientations[1:] * motion.orientations[:-1], axis=1) >= 0)


def test_strokes_chain_and_the_object_holds_still_between_them() -> None:
    first = line(0.0, 0.5, (400, 300), (500, 300))
    second = line(1.5, 2.0, (400, 300), (400, 200))
    animation = animation_from_drag(drag([{"samples": first}, {"samples": second}]))
    end_of_first = stroke_rotation(np.array(first)[:, 1:], center=(400, 300), radius=300)[-1]
    gap = (animation.frame_times > 0.5) & (animation.frame_times < 1.5)
    assert gap.sum() == 23
    assert np.all(
        np.degrees(angle_between(animation.frame_orientations[gap], end_of_first)) <= 0.05
    )
    drag2 = stroke_rotation(np.array(second)[:, 1:], center=(400, 300), radius=300)[-1]
    assert angle_between(
        animation.frame_orientations[-1], quaternion_multiply(drag2, end_of_first)
    ) < math.radians(0.05)


def test_drag_through_a_turned_camera_turns_the_object_in_world_space() -> None:
    camera = tuple(
        quaternion_from_axis_angle([0, 1, 0], np.pi / 2).tolist()
    )  # at +x, looking to −x
    q = sample_orientations(
        drag([{"samples": line(0, 0.2, (400, 300), (430, 300))}], view_orientation=camera)
    )
    facing_camera = rotate_vectors(q.orientations[-1], [1, 0, 0])
    assert (
        facing_camera[2] < -0.05 and abs(facing_camera[1]) < 1e-12
    )  # toward the camera's right, world −z
    same_drag_default_camera = sample_orientations(
        drag([{"samples": line(0, 0.2, (400, 300), (430, 300))}])
    )
    _, angle_a = axis_angle_from_quaternion(q.orientations[-1])
    _, angle_b = axis_angle_from_quaternion(same_drag_default_camera.orientations[-1])
    assert abs(angle_a - angle_b) < 1e-12


def test_samples_sharing_a_time_keep_the_last() -> None:
    motion = sample_orientations(
        drag([{"samples": [[0, 400, 300], [0.1, 410, 300], [0.1, 420, 300], [0.2, 430, 300]]}])
    )
    assert np.array_equal(motion.times, [0, 0.1, 0.2])
    expected = stroke_rotation(np.array([[400, 300], [420, 300]]), center=(400, 300), radius=300)[
        -1
    ]
    assert angle_between(motion.orientations[1], expected) < 1e-12


def test_time_starts_at_the_first_sample() -> None:
    animation = animation_from_drag(drag([{"samples": line(2.0, 3.0, (400, 300), (500, 300))}]))
    assert animation.key_times[0] == 0.0 and math.isclose(animation.duration, 1.0)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
@pytest.mark.parametrize("interpolation", ["slerp", "spline"])
@pytest.mark.parametrize("tolerance_deg", [0.05, 0.5])
def test_reduction_bound_holds_at_every_sample(
    path: Path, interpolation: str, tolerance_deg: float
) -> None:
    animation = animation_from_drag(
        parse_drag_path(path.read_text()),
        tolerance_deg=tolerance_deg,
        interpolation=interpolation,  # type: ignore[arg-type]
    )
    samples = animation.samples
    assert samples is not None
    rebuilt = sample_keyframes(
        animation.key_times, animation.key_orientations, samples.times, interpolation
    )  # type: ignore[arg-type]
    errors = np.degrees(angle_between(rebuilt, samples.orientations))
    assert errors.max() <= tolerance_deg
    assert math.isclose(
        math.degrees(animation.max_error), errors.max(), rel_tol=1e-9, abs_tol=1e-12
    )
    assert len(animation.key_times) < len(samples.times)


@settings(max_examples=25, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-30, 30), st.floats(-30, 30)), min_size=2, max_size=200),
    st.sampled_from(["shoemake", "sphere", "bell", "holroyd"]),
    st.floats(0.01, 5.0),
)
def test_reduction_bound_on_random_drags(
    steps: list[tuple[float, float]], mode: str, tolerance_deg: float
) -> None:
    xy = np.array([400.0, 300.0]) + np.cumsum(np.array(steps), axis=0)
    t = np.arange(len(xy)) / 120.0
    motion = sample_orientations(drag([{"samples": np.column_stack([t, xy]).tolist()}], mode=mode))
    keys, max_error = reduce_keyframes(
        motion.times, motion.orientations, math.radians(tolerance_deg)
    )
    errors = interpolation_errors(motion.times, motion.orientations, keys)
    assert np.degrees(errors.max()) <= tolerance_deg
    assert max_error == errors.max()
    assert keys[0] == 0 and keys[-1] == len(motion.times) - 1


def test_looser_tolerance_keeps_fewer_keys() -> None:
    drag_path = parse_drag_path(EXAMPLES[0].read_text())
    counts = [
        len(animation_from_drag(drag_path, tolerance_deg=tol).key_times)
        for tol in (0.01, 0.1, 1.0, 10.0)
    ]
    assert counts == sorted(counts, reverse=True) and counts[0] > counts[-1]


def smooth_drag(n: int = 3000) -> Any:
    t = np.arange(n) / 500.0
    xy = np.column_stack([400 + 220 * np.sin(0.7 * t), 300 + 180 * np.sin(1.1 * t + 0.3)])
    return drag([{"samples": np.column_stack([t, xy]).tolist()}])


def test_reduction_is_close_to_the_greedy_search() -> None:
    for drag_path in [smooth_drag(), *(parse_drag_path(p.read_text()) for p in EXAMPLES)]:
        motion = sample_orientations(drag_path)
        tolerance = math.radians(0.05)
        keys, _ = reduce_keyframes(motion.times, motion.orientations, tolerance)
        greedy = baseline.greedy_reduction(
            motion.times.tolist(), [tuple(q) for q in motion.orientations.tolist()], tolerance
        )
        assert len(keys) <= 1.05 * len(greedy) + 2


def test_frames_come_from_the_keyframes_alone() -> None:
    animation = animation_from_drag(parse_drag_path(EXAMPLES[0].read_text()))
    document = json.loads(json.dumps(animation_document(animation)))
    times = np.array([k["time"] for k in document["keyframes"]])
    keys = np.array([k["orientation"] for k in document["keyframes"]])
    frames = np.array([f["orientation"] for f in document["frames"]])
    frame_times = np.array([f["time"] for f in document["frames"]])
    assert np.all(angle_between(sample_keyframes(times, keys, frame_times), frames) < 1e-12)
    loop_frames = baseline.sample_frames(
        times.tolist(), [tuple(k) for k in keys.tolist()], animation.fps
    )
    assert np.all(angle_between(np.array(loop_frames), frames) < 1e-9)
    assert [f["index"] for f in document["frames"]] == list(range(len(frames)))
    assert np.allclose(frame_times, np.arange(len(frames)) / 24)


def flick(spin: dict[str, float] | None, release_pause: float = 0.0) -> Any:
    samples = line(0.0, 0.1, (380, 300), (460, 300), n=13)
    if release_pause:
        samples.append([0.1 + release_pause, 460, 300])
    return drag([{"samples": samples, "spin": spin}])


def test_spin_keeps_turning_and_slows_to_rest() -> None:
    motion = sample_orientations(flick({"deceleration_deg_s2": 720}))
    release = np.searchsorted(motion.times, 0.1)
    after = motion.orientations[release:]
    axes, _ = axis_angle_from_quaternion(
        quaternion_multiply(after[1:], quaternion_conjugate(after[0]))
    )
    assert np.allclose(np.abs(axes[:, 1]), 1.0, atol=1e-9)  # about the drag's axis (+y)
    speed = angle_between(after[1:], after[:-1]) / np.diff(motion.times[release:])
    assert np.all(np.diff(speed) < 0)  # constant deceleration…
    accel = np.diff(speed) / np.diff(motion.times[release:])[1:]
    assert np.allclose(accel, -np.radians(720), rtol=0.02)
    release_speed = angle_between(
        motion.orientations[release], motion.orientations[release - 1]
    ) / (0.1 / 12)
    assert math.isclose(speed[0], release_speed, rel_tol=0.05)
    stop = 0.1 + release_speed / np.radians(720)
    assert math.isclose(motion.times[-1], stop, rel_tol=0.05)  # …until it stops


def test_no_spin_when_released_at_rest_or_not_asked() -> None:
    assert sample_orientations(flick(None)).duration == pytest.approx(0.1)
    assert sample_orientations(
        flick({"deceleration_deg_s2": 720}, release_pause=0.2)
    ).duration == pytest.approx(0.3)
    spinning = sample_orientations(flick({"deceleration_deg_s2": 720}, release_pause=0.05))
    assert spinning.duration > 0.3


def test_the_next_press_catches_a_spinning_object() -> None:
    samples = line(0.0, 0.1, (380, 300), (460, 300), n=13)
    still = [[0.3, 400, 300], [0.5, 400, 300]]
    motion = sample_orientations(
        drag([{"samples": samples, "spin": {"deceleration_deg_s2": 90}}, {"samples": still}])
    )
    at_press = motion.orientations[np.searchsorted(motion.times, 0.3)]
    assert np.degrees(angle_between(at_press, motion.orientations[-1])) < 1e-9  # held where caught
    spin_only = sample_orientations(
        drag([{"samples": samples, "spin": {"deceleration_deg_s2": 90}}])
    )
    assert spin_only.duration > 1.0 and math.isclose(motion.duration, 0.5)


@pytest.mark.parametrize(
    ("frames", "degrees"), [(48, 360.0), (24, -360.0), (10, 90.0), (1, 360.0), (100, 720.0)]
)
def test_turntable(frames: int, degrees: float) -> None:
    animation = turntable_animation(frames=frames, axis=(0, 2, 0), degrees=degrees, fps=24)
    assert len(animation.frame_times) == frames
    angles = np.array(
        [float(axis_angle_from_quaternion(q)[1]) for q in animation.frame_orientations]
    )
    step = np.radians(abs(degrees)) / frames
    steps = angle_between(animation.frame_orientations[1:], animation.frame_orientations[:-1])
    assert np.allclose(steps, step, atol=1e-12)
    assert angles[0] == 0.0
    key_steps = np.degrees(
        angle_between(animation.key_orientations[1:], animation.key_orientations[:-1])
    )
    assert np.all(key_steps < 180.0)
    if abs(degrees) >= 360 and frames > 1:
        assert len(animation.key_times) >= 4
    front = rotate_vectors(animation.frame_orientations[min(1, frames - 1)], [0, 0, 1])
    if frames > 1:
        assert np.sign(front[0]) == np.sign(
            degrees
        )  # positive turns are counter-clockwise about +y


def test_turntable_starts_from_the_initial_orientation() -> None:
    start = quaternion_from_axis_angle([1, 0, 0], 0.5)
    animation = turntable_animation(frames=8, initial_orientation=start)
    assert angle_between(animation.frame_orientations[0], start) == 0.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"fps": 0}, "fps"),
        ({"tolerance_deg": -1}, "tolerance_deg"),
        ({"interpolation": "cubic"}, "interpolation"),
    ],
)
def test_bad_settings(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        animation_from_drag(parse_drag_path(EXAMPLES[0].read_text()), **kwargs)


def test_empty_drag_is_one_still_frame() -> None:
    start = tuple(quaternion_from_axis_angle([0, 0, 1], 1.0).tolist())
    animation = animation_from_drag(drag([], initial_orientation=start))
    assert len(animation.frame_times) == 1 and animation.duration == 0.0
    assert angle_between(animation.frame_orientations[0], np.array(start)) < 1e-12
    assert angle_between(animation.frame_orientations[0], IDENTITY) > 0.9
