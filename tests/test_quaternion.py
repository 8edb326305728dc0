"""Quaternion algebra: products, conversions, and agreement between representations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from service.rotation import (
    IDENTITY,
    angle_between,
    axis_angle_from_quaternion,
    make_sign_continuous,
    matrix_from_axis_angle,
    matrix_from_quaternion,
    quaternion_conjugate,
    quaternion_from_axis_angle,
    quaternion_from_matrix,
    quaternion_from_rotation,
    quaternion_from_vectors,
    quaternion_inverse,
    quaternion_multiply,
    rotate_vectors,
    rotation_from_quaternion,
    transform_from_quaternion,
)

from .helpers import same_rotation, unit_quaternions, unit_vectors

angles = st.floats(min_value=-2 * np.pi, max_value=2 * np.pi, allow_nan=False)


def test_hamilton_units() -> None:
    i, j, k = np.eye(4)[1:]
    assert np.allclose(quaternion_multiply(i, j), k)
    assert np.allclose(quaternion_multiply(j, k), i)
    assert np.allclose(quaternion_multiply(k, i), j)
    assert np.allclose(quaternion_multiply(j, i), -k)
    assert np.allclose(quaternion_multiply(i, i), -IDENTITY)


@given(unit_quaternions(), unit_quaternions(), unit_vectors())
def test_product_applies_right_factor_first(a: np.ndarray, b: np.ndarray, v: np.ndarray) -> None:
    composed = rotate_vectors(quaternion_multiply(a, b), v)
    assert np.allclose(composed, rotate_vectors(a, rotate_vectors(b, v)), atol=1e-12)


@given(unit_quaternions(), unit_vectors())
def test_rotate_vectors_is_q_p_q_inverse(q: np.ndarray, v: np.ndarray) -> None:
    pure = np.concatenate([[0.0], v])
    expected = quaternion_multiply(quaternion_multiply(q, pure), quaternion_inverse(q))
    assert np.allclose(rotate_vectors(q, v), expected[1:], atol=1e-12)
    assert np.allclose(matrix_from_quaternion(q) @ v, expected[1:], atol=1e-12)


def test_inverse_of_non_unit_quaternion() -> None:
    q = np.array([1.0, 2.0, -3.0, 0.5])
    assert np.allclose(quaternion_multiply(q, quaternion_inverse(q)), IDENTITY)


@given(unit_quaternions())
def test_matrix_agrees_with_scipy(q: np.ndarray) -> None:
    expected = Rotation.from_quat(q, scalar_first=True).as_matrix()
    assert np.allclose(matrix_from_quaternion(q), expected, atol=1e-12)
    assert same_rotation(quaternion_from_rotation(rotation_from_quaternion(q)), q)


@given(unit_quaternions())
def test_matrix_round_trip(q: np.ndarray) -> None:
    back = quaternion_from_matrix(matrix_from_quaternion(q))
    assert same_rotation(back, q, atol=1e-7)
    assert back[0] >= 0.0


@pytest.mark.parametrize(
    "axis",
    [(1, 1, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, -2, 3), (-1, -1, -1)],
)
@pytest.mark.parametrize("offset", [0.0, 1e-9, -1e-9, 1e-6, -1e-4])
def test_matrix_round_trip_near_half_turn(axis: tuple[float, ...], offset: float) -> None:
    axis_unit = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    q = quaternion_from_axis_angle(axis_unit, np.pi + offset)
    for m in (matrix_from_quaternion(q), transform_from_quaternion(q)):
        back = quaternion_from_matrix(m)
        assert angle_between(back, q) < 1e-12
    back_axis, back_angle = axis_angle_from_quaternion(
        quaternion_from_matrix(matrix_from_quaternion(q))
    )
    assert abs(back_angle - (np.pi - abs(offset))) < 1e-12
    assert abs(abs(back_axis @ axis_unit) - 1.0) < 1e-12


def test_transform_is_homogeneous() -> None:
    q = quaternion_from_axis_angle([0, 0, 1], np.pi / 2)
    m = transform_from_quaternion(q)
    assert m.shape == (4, 4)
    assert np.allclose(m @ [1, 0, 0, 1], [0, 1, 0, 1])
    assert np.allclose(m[3], [0, 0, 0, 1]) and np.allclose(m[:3, 3], 0)


@given(unit_vectors(), angles)
def test_lecture_matrix_equals_quaternion_matrix(axis: np.ndarray, angle: float) -> None:
    m = matrix_from_axis_angle(axis, angle)
    q = quaternion_from_axis_angle(axis, angle)
    assert np.allclose(m[:3, :3], matrix_from_quaternion(q), atol=1e-12)
    assert np.allclose(m[3], [0, 0, 0, 1]) and np.allclose(m[:3, 3], 0.0)


@given(unit_vectors(), angles, unit_vectors())
def test_lecture_matrix_is_rodrigues(axis: np.ndarray, angle: float, p: np.ndarray) -> None:
    rodrigues = (
        np.cos(angle) * p
        + (1 - np.cos(angle)) * (axis @ p) * axis
        + np.sin(angle) * np.cross(axis, p)
    )
    assert np.allclose(matrix_from_axis_angle(axis, angle)[:3, :3] @ p, rodrigues, atol=1e-12)


def test_lecture_matrix_columns_are_images_of_the_basis() -> None:
    axis, angle = np.array([1.0, 2.0, 2.0]) / 3.0, 0.7
    m = matrix_from_axis_angle(axis, angle)[:3, :3]
    for i, e in enumerate(np.eye(3)):
        assert np.allclose(m[:, i], rotate_vectors(quaternion_from_axis_angle(axis, angle), e))


@given(unit_vectors(), st.floats(min_value=0.0, max_value=np.pi))
def test_axis_angle_round_trip(axis: np.ndarray, angle: float) -> None:
    q = quaternion_from_axis_angle(axis, angle)
    back_axis, back_angle = axis_angle_from_quaternion(q)
    assert abs(back_angle - angle) < 1e-9
    if 1e-6 < angle < np.pi - 1e-6:
        assert np.allclose(back_axis, axis, atol=1e-9)


def test_axis_angle_of_identity_and_negated() -> None:
    axis, angle = axis_angle_from_quaternion(IDENTITY)
    assert angle == 0.0 and np.allclose(axis, [1, 0, 0])
    q = quaternion_from_axis_angle([0, 1, 0], 0.5)
    assert np.isclose(axis_angle_from_quaternion(-q)[1], 0.5)


def test_zero_axis_is_refused() -> None:
    with pytest.raises(ValueError, match="zero vector"):
        quaternion_from_axis_angle([0, 0, 0], 1.0)
    with pytest.raises(ValueError, match="zero vector"):
        matrix_from_axis_angle([0, 0, 0], 1.0)


@given(unit_quaternions(), unit_quaternions())
def test_angle_between_matches_formula_and_ignores_sign(a: np.ndarray, b: np.ndarray) -> None:
    expected = 2 * np.arccos(np.clip(abs(a @ b), 0, 1))
    assert abs(angle_between(a, b) - expected) < 1e-6
    assert abs(angle_between(a, -b) - angle_between(a, b)) < 1e-12
    assert 0.0 <= angle_between(a, b) <= np.pi + 1e-12


def test_angle_between_is_exact_for_tiny_angles() -> None:
    q = quaternion_from_axis_angle([0, 0, 1], 1e-10)
    assert abs(angle_between(IDENTITY, q) - 1e-10) < 1e-22


@given(st.lists(unit_quaternions(), min_size=2, max_size=30))
def test_sign_continuity(quats: list[np.ndarray]) -> None:
    q = np.array(quats)
    out = make_sign_continuous(q)
    assert np.all(np.sum(out[1:] * out[:-1], axis=1) >= 0.0)
    assert np.all(angle_between(out, q) < 1e-12)
    assert np.array_equal(out[0], q[0])


@given(unit_vectors(), unit_vectors())
@settings(max_examples=200)
def test_quaternion_from_vectors_takes_a_to_b(a: np.ndarray, b: np.ndarray) -> None:
    q = quaternion_from_vectors(a, b)
    assert np.allclose(rotate_vectors(q, a), b, atol=1e-9)
    expected_angle = np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b)
    assert abs(angle_between(IDENTITY, q) - expected_angle) < 1e-7


def test_quaternion_from_opposite_vectors_is_a_defined_half_turn() -> None:
    for a in np.eye(3):
        q = quaternion_from_vectors(a, -a)
        assert np.all(np.isfinite(q))
        assert np.allclose(rotate_vectors(q, a), -a)


def test_conjugate_is_inverse_for_unit() -> None:
    q = quaternion_from_axis_angle([1, 2, 3], 0.4)
    assert np.allclose(quaternion_conjugate(q), quaternion_inverse(q))


def test_broadcasting_over_batches() -> None:
    q = quaternion_from_axis_angle(np.eye(3), np.array([0.1, 0.2, 0.3]))
    assert quaternion_multiply(q, IDENTITY).shape == (3, 4)
    assert matrix_from_quaternion(q[None]).shape == (1, 3, 3, 3)
    assert quaternion_from_matrix(matrix_from_quaternion(q[None])).shape == (1, 3, 4)


def test_nearly_opposite_vectors_keep_their_small_difference() -> None:
    tiny = 1.30609381e-09  # once found by Hypothesis: 1 + a·b rounded to 0
    a = np.array([1.0, 0.0, tiny]) / np.linalg.norm([1.0, 0.0, tiny])
    b = np.array([-1.0, 0.0, 0.0])
    q = quaternion_from_vectors(a, b)
    assert np.allclose(rotate_vectors(q, a), b, atol=1e-15)
    assert abs(angle_between(IDENTITY, q) - (np.pi - tiny)) < 1e-15
