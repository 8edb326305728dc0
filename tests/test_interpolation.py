"""Slerp, the rotation spline, and frame times."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from service.rotation import (
    IDENTITY,
    angle_between,
    frame_times,
    quaternion_from_axis_angle,
    sample_keyframes,
    slerp,
)

from .helpers import unit_quaternions

fractions = st.floats(min_value=0.0, max_value=1.0)


@given(unit_quaternions(), unit_quaternions())
def test_slerp_endpoints_are_exact(a: np.ndarray, b: np.ndarray) -> None:
    assert np.array_equal(slerp(a, b, 0.0), a)
    end = slerp(a, b, 1.0)
    assert np.array_equal(end, b) or np.array_equal(end, -b)


@given(unit_quaternions(), unit_quaternions(), fractions)
def test_slerp_is_unit_and_on_the_short_great_circle(
    a: np.ndarray, b: np.ndarray, u: float
) -> None:
    q = slerp(a, b, u)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    total = angle_between(a, b)
    assert total <= np.pi + 1e-12
    # Constant angular speed: the angle covered is u of the whole, the rest remains.
    assert abs(angle_between(a, q) - u * total) < 1e-6
    assert abs(angle_between(q, b) - (1 - u) * total) < 1e-6


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_slerp_between_the_same_rotation_has_no_nan(sign: float) -> None:
    q = quaternion_from_axis_angle([1, 2, 3], 0.9)
    out = slerp(q, sign * q, np.linspace(0, 1, 11))
    assert np.all(np.isfinite(out))
    assert np.all(angle_between(out, q) < 1e-12)


def test_slerp_takes_the_short_way() -> None:
    a = IDENTITY
    b = -quaternion_from_axis_angle([0, 0, 1], np.radians(40))  # stored "long way" sign
    mid = slerp(a, b, 0.5)
    assert abs(np.degrees(angle_between(a, mid)) - 20) < 1e-9


def test_sample_keyframes_slerp_hits_keys_and_holds_outside() -> None:
    times = np.array([0.0, 1.0, 3.0])
    keys = quaternion_from_axis_angle([0, 1, 0], np.radians([0, 90, 100]))
    out = sample_keyframes(times, keys, np.array([-1.0, 0.0, 0.5, 1.0, 2.0, 3.0, 4.0]))
    assert np.allclose(np.degrees(angle_between(IDENTITY, out)), [0, 0, 45, 90, 95, 100, 100])


def test_spline_passes_through_keys_and_is_smooth() -> None:
    times = np.array([0.0, 0.5, 1.0, 2.0, 2.5])
    keys = quaternion_from_axis_angle(
        np.array([[0, 1, 0], [1, 1, 0], [0, 1, 1], [1, 0, 0], [0, 0, 1]]), [0, 0.6, 1.1, 1.9, 2.2]
    )
    assert np.all(angle_between(sample_keyframes(times, keys, times, "spline"), keys) < 1e-9)
    fine = np.linspace(0, 2.5, 5001)
    q = sample_keyframes(times, keys, fine, "spline")
    speed = angle_between(q[1:], q[:-1]) / np.diff(fine)
    # C²: angular speed changes smoothly across the keys, no kinks as in slerp.
    assert np.max(np.abs(np.diff(speed))) < 0.01
    slerped = sample_keyframes(times, keys, fine, "slerp")
    slerp_speed = angle_between(slerped[1:], slerped[:-1]) / np.diff(fine)
    assert np.max(np.abs(np.diff(slerp_speed))) > 0.1


def test_single_key_is_constant() -> None:
    q = quaternion_from_axis_angle([0, 0, 1], 0.3)
    for method in ("slerp", "spline"):
        out = sample_keyframes(np.zeros(1), q[None], np.array([0.0, 1.0]), method)
        assert np.all(angle_between(out, q) == 0.0)


@pytest.mark.parametrize(
    ("duration", "fps", "count"),
    [(1.5, 24, 37), (0.0, 24, 1), (1.0, 30, 31), (0.999, 24, 24), (1 / 3, 3, 2), (2.0, 23.976, 48)],
)
def test_frame_times(duration: float, fps: float, count: int) -> None:
    t = frame_times(duration, fps)
    assert len(t) == count
    assert np.allclose(t, np.arange(count) / fps)


def test_frame_times_refuses_bad_fps() -> None:
    with pytest.raises(ValueError, match="fps"):
        frame_times(1.0, 0.0)
