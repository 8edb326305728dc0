"""Euler angles: all 24 conventions, unwrapped curves, gimbal lock."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from service.rotation import (
    SEQUENCES,
    angle_between,
    euler_curve_from_quaternions,
    euler_from_quaternion,
    gimbal_lock_mask,
    matrix_from_axis_angle,
    quaternion_from_axis_angle,
    quaternion_from_euler,
    quaternion_multiply,
)
from service.rotation.euler import check_sequence

from .helpers import unit_quaternions

ALL = [*SEQUENCES, *(s.lower() for s in SEQUENCES)]


def test_there_are_twelve_sequences_each_way() -> None:
    assert len(set(SEQUENCES)) == 12
    assert all(s[0] != s[1] and s[1] != s[2] for s in SEQUENCES)


@pytest.mark.parametrize("sequence", ALL)
@given(q=unit_quaternions())
def test_round_trip(sequence: str, q: np.ndarray) -> None:
    angles = euler_from_quaternion(q, sequence)
    # scipy snaps the third angle to 0 within ~1e-7 rad of gimbal lock, losing up to ~4x that.
    assert angle_between(quaternion_from_euler(angles, sequence), q) < 1e-6


def test_intrinsic_and_extrinsic_composition_order() -> None:
    a, b, c = 0.3, -0.4, 1.1
    rx = quaternion_from_axis_angle([1, 0, 0], a)
    ry = quaternion_from_axis_angle([0, 1, 0], b)
    rz = quaternion_from_axis_angle([0, 0, 1], c)
    intrinsic = quaternion_multiply(quaternion_multiply(rx, ry), rz)
    extrinsic = quaternion_multiply(quaternion_multiply(rz, ry), rx)
    assert angle_between(quaternion_from_euler([a, b, c], "XYZ"), intrinsic) < 1e-12
    assert angle_between(quaternion_from_euler([a, b, c], "xyz"), extrinsic) < 1e-12


def test_the_lectures_x_y_z_rolls() -> None:
    """The lecture's R(θ1, θ2, θ3) is a product of x, y and z rolls, each the inverse rotation."""
    t1, t2, t3 = 0.2, 0.5, -0.7
    rolls = [
        matrix_from_axis_angle(axis, -t)[:3, :3]
        for axis, t in zip(np.eye(3), (t1, t2, t3), strict=True)
    ]
    lecture = rolls[0] @ rolls[1] @ rolls[2]
    q = quaternion_from_euler([-t1, -t2, -t3], "XYZ")
    assert angle_between(q, quaternion_from_euler(euler_from_quaternion(q, "XYZ"), "XYZ")) < 1e-12
    from service.rotation import matrix_from_quaternion

    assert np.allclose(matrix_from_quaternion(q), lecture)


@pytest.mark.parametrize("sequence", [s for s in ALL if s[0].upper() != s[2].upper()])
@pytest.mark.parametrize("middle", [np.pi / 2, -np.pi / 2])
def test_tait_bryan_gimbal_lock_flag_at_plus_minus_90(sequence: str, middle: float) -> None:
    q = quaternion_from_euler([[0.4, middle, 0.3], [0.4, middle * 0.9, 0.3]], sequence)
    with np.errstate(all="raise"):
        angles = euler_from_quaternion(q, sequence)
    assert gimbal_lock_mask(angles, sequence).tolist() == [True, False]
    assert np.all(angle_between(quaternion_from_euler(angles, sequence), q) < 1e-9)


@pytest.mark.parametrize("sequence", [s for s in ALL if s[0].upper() == s[2].upper()])
@pytest.mark.parametrize("middle", [0.0, np.pi])
def test_proper_euler_gimbal_lock_flag_at_0_and_180(sequence: str, middle: float) -> None:
    q = quaternion_from_euler([[0.4, middle, 0.3], [0.4, 1.0, 0.3]], sequence)
    angles = euler_from_quaternion(q, sequence)
    assert gimbal_lock_mask(angles, sequence).tolist() == [True, False]


def test_gimbal_lock_tolerance_band() -> None:
    angles = np.radians([[0, 89.6, 0], [0, 89.4, 0]])
    assert gimbal_lock_mask(angles, "XYZ").tolist() == [True, False]
    assert gimbal_lock_mask(angles, "XYZ", tolerance_deg=1.0).tolist() == [True, True]


@pytest.mark.parametrize("sequence", ALL)
def test_curve_of_a_tumbling_motion_is_recovered_unwrapped(sequence: str) -> None:
    t = np.linspace(0.0, 4.0, 801)
    middle = (1.2 if sequence[0].upper() == sequence[2].upper() else 0.0) + 0.5 * np.sin(3 * t)
    original = np.stack([0.3 + 4.0 * t, middle, -0.2 - 3.0 * t], axis=1)  # several turns
    curve = euler_curve_from_quaternions(quaternion_from_euler(original, sequence), sequence)
    assert np.allclose(curve.angles, original, atol=1e-9)
    assert not curve.gimbal_lock.any()


def test_curve_passes_through_gimbal_lock_continuously() -> None:
    middle = np.linspace(np.radians(60), np.radians(120), 121)  # through 90° exactly
    angles = np.stack([np.full_like(middle, 0.5), middle, np.full_like(middle, -0.25)], axis=1)
    q = quaternion_from_euler(angles, "XYZ")
    curve = euler_curve_from_quaternions(q, "XYZ")
    assert curve.gimbal_lock[60] and not curve.gimbal_lock[0]
    assert np.all(angle_between(quaternion_from_euler(curve.angles, "XYZ"), q) < 1e-9)
    assert np.max(np.abs(np.diff(curve.angles, axis=0))) < 0.05
    assert np.allclose(curve.degrees, np.degrees(curve.angles))


def test_unknown_sequence_is_refused() -> None:
    for bad in ("XXY", "XYz", "ABC", "XY"):
        with pytest.raises(ValueError, match="Euler sequence"):
            check_sequence(bad)
