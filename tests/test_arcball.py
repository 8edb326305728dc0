"""The arcball mappings, constraints and the two-reflection rotator."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from service.rotation import (
    CONSTRAINT_NAMES,
    IDENTITY,
    MODES,
    TransvectionRotator,
    angle_between,
    axis_angle_from_quaternion,
    ball_coordinates,
    bell_points,
    constrain_to_axis,
    cumulative_product,
    lift_to_ball,
    matrix_from_quaternion,
    nearest_axis,
    quaternion_from_axis_angle,
    quaternion_multiply,
    rotate_vectors,
    sphere_points,
    stroke_rotation,
)

from .helpers import unit_quaternions, unit_vectors

CENTER, RADIUS = np.array([400.0, 300.0]), 300.0


def rotate(xy: np.ndarray, mode: str, **kwargs: object) -> np.ndarray:
    return stroke_rotation(xy, center=CENTER, radius=RADIUS, mode=mode, **kwargs)  # type: ignore[arg-type]


def circle(center: tuple[float, float], r: float, n: int = 400, turns: float = 1.0) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi * turns, n)
    return np.stack([center[0] + r * np.cos(a), center[1] + r * np.sin(a)], axis=1)


def test_ball_coordinates_flip_y() -> None:
    p = ball_coordinates([[400, 300], [700, 300], [400, 0], [100, 600]], CENTER, RADIUS)
    assert np.allclose(p, [[0, 0], [1, 0], [0, 1], [-1, -1]])


def test_sphere_lift_matches_the_lecture_code() -> None:
    p = np.array([[0.0, 0.0], [0.6, 0.0], [1.0, 0.0], [2.0, 2.0], [0.3, -0.4]])
    points = sphere_points(p)
    assert np.allclose(points[0], [0, 0, 1])
    assert np.allclose(points[1], [0.6, 0, 0.8])
    assert np.allclose(points[2], [1, 0, 0])  # exactly on the rim
    assert np.allclose(points[3], [np.sqrt(0.5), np.sqrt(0.5), 0])  # outside → rim
    assert np.allclose(np.linalg.norm(points, axis=1), 1.0)


def test_bell_sheet_is_continuous_at_the_seam() -> None:
    r = np.sqrt(0.5)
    inside, outside = bell_points([[r - 1e-9, 0.0], [r + 1e-9, 0.0]])
    assert np.allclose(inside, outside, atol=1e-8)
    far = bell_points([[3.0, 4.0]])[0]
    assert np.isclose(far[2], 0.5 / 5.0)


def test_every_mode_lifts_to_unit_front_points() -> None:
    p = np.random.default_rng(0).uniform(-2, 2, (200, 2))
    for mode in MODES:
        points = lift_to_ball(p, mode)
        assert np.allclose(np.linalg.norm(points, axis=1), 1.0)
        assert np.all(points[:, 2] >= 0.0)


@pytest.mark.parametrize("mode", ["shoemake", "holroyd"])
@pytest.mark.parametrize("loop", [((450, 280), 80.0), ((400, 300), 420.0), ((600, 300), 250.0)])
def test_closed_loops_return_to_the_start(
    mode: str, loop: tuple[tuple[float, float], float]
) -> None:
    xy = circle(*loop)  # inside the circle, all outside it, and across the rim
    q = rotate(xy, mode)
    assert angle_between(q[-1], IDENTITY) <= 1e-9
    assert angle_between(q, IDENTITY).max() > 0.5  # it did turn on the way


@pytest.mark.parametrize("mode", ["sphere", "bell"])
def test_closed_loops_leave_incremental_modes_turned(mode: str) -> None:
    q = rotate(circle((450, 280), 120.0), mode)
    assert np.degrees(angle_between(q[-1], IDENTITY)) > 1.0


@pytest.mark.parametrize("mode", ["shoemake", "holroyd"])
@given(st.lists(st.tuples(st.floats(0, 800), st.floats(0, 600)), min_size=3, max_size=3))
def test_strokes_compose_transitively(mode: str, points: list[tuple[float, float]]) -> None:
    a, b, c = np.array(points)
    ab = rotate(np.array([a, b]), mode)[-1]
    bc = rotate(np.array([b, c]), mode)[-1]
    ac = rotate(np.array([a, c]), mode)[-1]
    assert angle_between(quaternion_multiply(bc, ab), ac) < 1e-9


def test_centre_to_rim_is_a_half_turn_in_shoemake() -> None:
    diagonal = CENTER + RADIUS * np.array([np.cos(0.8), -np.sin(0.8)])
    for end in ([700, 300], [400, 0], diagonal):
        q = rotate(np.array([[400, 300], end]), "shoemake")[-1]
        assert abs(angle_between(q, IDENTITY) - np.pi) < 1e-12


def test_centre_to_rim_is_a_quarter_turn_in_sphere() -> None:
    q = rotate(np.array([[400, 300], [700, 300]]), "sphere")[-1]
    assert abs(angle_between(q, IDENTITY) - np.pi / 2) < 1e-12


@pytest.mark.parametrize("mode", MODES)
def test_small_plus_x_drag_moves_the_front_toward_plus_x(mode: str) -> None:
    q = rotate(np.array([[400, 300], [404, 300]]), mode)[-1]
    front = rotate_vectors(q, [0, 0, 1])
    assert front[0] > 0.0 and abs(front[1]) < 1e-12
    up_drag = rotate(np.array([[400, 300], [400, 296]]), mode)[-1]  # screen y up is +y
    assert rotate_vectors(up_drag, [0, 0, 1])[1] > 0.0


@settings(max_examples=50)
@given(st.lists(st.tuples(st.floats(220, 580), st.floats(120, 480)), min_size=2, max_size=20))
def test_grabbed_point_stays_under_the_cursor_in_sphere_mode(
    points: list[tuple[float, float]],
) -> None:
    xy = np.array(points)
    inside = np.linalg.norm(ball_coordinates(xy, CENTER, RADIUS), axis=1) < 0.999
    xy = xy[inside]
    if len(xy) < 2:
        return
    q = rotate(xy, "sphere")
    cursor = sphere_points(ball_coordinates(xy, CENTER, RADIUS))
    assert np.allclose(rotate_vectors(q, cursor[0]), cursor, atol=1e-9)


CONSTRAINTS = [*CONSTRAINT_NAMES, (1.0, 2.0, -0.5)]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("constraint", CONSTRAINTS)
def test_constrained_drags_rotate_about_the_axis(mode: str, constraint: object) -> None:
    body = quaternion_from_axis_angle([1, 1, 0], 0.7)
    xy = np.array([[330, 250], [360, 240], [420, 320], [700, 500], [390, 330]])
    q = rotate(xy, mode, constraint=constraint, body_orientation=body)
    axes, angles = axis_angle_from_quaternion(q[1:])
    from service.rotation import constraint_axis
    from service.rotation import lift_to_ball as lift

    press = lift(ball_coordinates(xy[:1], CENTER, RADIUS), mode)[0]  # type: ignore[arg-type]
    expected = constraint_axis(constraint, press, body)
    assert expected is not None
    turned = angles > 1e-9
    assert turned.any()
    assert np.allclose(np.abs(axes[turned] @ expected), 1.0, atol=1e-9)


def test_body_axes_are_the_objects_axes_at_the_press() -> None:
    body = quaternion_from_axis_angle([0, 0, 1], np.pi / 2)  # object's x now points up (view y)
    q = rotate(
        np.array([[300, 300], [500, 300]]), "shoemake", constraint="body-x", body_orientation=body
    )[-1]
    axis, angle = axis_angle_from_quaternion(q)
    assert angle > 0.1 and np.allclose(np.abs(axis), [0, 1, 0], atol=1e-12)


def test_nearest_axis_picks_the_arc_through_the_press() -> None:
    # A press right of centre lies on the view-y circle (the x–z plane)…
    assert nearest_axis(sphere_points([0.999, 0.0]), np.eye(3)) == 1
    # …a press near the rim off the screen axes is nearest the view-z circle (the rim)…
    assert nearest_axis(sphere_points([0.7, 0.69]), np.eye(3)) == 2
    # …and near the centre it is the circle the press is offset along.
    assert nearest_axis(sphere_points([0.2, 0.01]), np.eye(3)) == 1
    assert nearest_axis(sphere_points([0.01, 0.2]), np.eye(3)) == 0


def test_nearest_choice_is_fixed_for_the_stroke() -> None:
    xy = np.array([CENTER + RADIUS * np.array([0.7, -0.69]), [400, 150], [450, 450]])  # view-z
    q = rotate(xy, "shoemake", constraint="nearest-view")
    axes, _angles = axis_angle_from_quaternion(q[1:])
    assert np.allclose(np.abs(axes[:, 2]), 1.0)


def test_degenerate_inputs_give_defined_results() -> None:
    for mode in MODES:
        still = rotate(np.array([[400, 300]] * 5), mode)  # zero-length drag at the centre
        assert np.all(angle_between(still, IDENTITY) == 0.0)
        rim = rotate(np.array([[700, 300], [400, 0], [100, 300]]), mode)
        assert np.all(np.isfinite(rim))
        on_axis = rotate(np.array([[400, 300], [420, 310]]), mode, constraint="view-z")
        assert np.all(np.isfinite(on_axis))
    # A point on the constraint axis goes to a fixed point of the circle.
    assert np.allclose(constrain_to_axis([0, 0, 1], [0, 0, 1]), [1, 0, 0])
    assert np.allclose(constrain_to_axis([0, 0, -1], [0, 0, -1]), [1, 0, 0])
    assert np.allclose(constrain_to_axis([1, 0, 0], [1, 0, 0]), [0, 1, 0])


def test_single_sample_stroke_is_identity() -> None:
    for mode in MODES:
        assert np.array_equal(rotate(np.array([[123, 45]]), mode), IDENTITY[None])


def test_rim_to_opposite_rim_in_shoemake_is_a_full_turn() -> None:
    q = rotate(np.array([[100, 300], [700, 300]]), "shoemake")[-1]
    assert angle_between(q, IDENTITY) < 1e-12  # twice the half-turn arc: 360°


@given(st.lists(unit_quaternions(), min_size=1, max_size=40))
def test_cumulative_product_equals_sequential_products(quats: list[np.ndarray]) -> None:
    q = np.array(quats)
    running = IDENTITY
    expected = []
    for step in q:
        running = quaternion_multiply(step, running)
        expected.append(running)
    assert np.all(angle_between(cumulative_product(q), np.array(expected)) < 1e-9)


@settings(max_examples=30)
@given(st.lists(st.tuples(st.floats(-15, 15), st.floats(-15, 15)), min_size=2, max_size=60))
def test_transvection_rotator_equals_sphere_mode(steps: list[tuple[float, float]]) -> None:
    xy = np.array([400.0, 300.0]) + np.cumsum(np.array(steps), axis=0)
    rotator = TransvectionRotator(800, 600)
    rotator.drag(xy)
    q = rotate(xy, "sphere")[-1]
    assert np.allclose(rotator.view_matrix()[:3, :3], matrix_from_quaternion(q), atol=1e-9)


def test_rotator_view_set_up() -> None:
    rotator = TransvectionRotator(640, 480)
    rotator.set_view(direction=(0, 0, 10), up=(0, 1, 0.2), distance=10.0)
    m = rotator.view_matrix()
    assert np.allclose(m[:3, :3], np.eye(3)) and m[2, 3] == -10.0
    rotator.set_view(direction=(1, 0, 0), up=(0, 1, 0))
    assert np.allclose(rotator.frame @ rotator.frame.T, np.eye(3))
    assert np.allclose(rotator.frame[2], [1, 0, 0])
    assert np.allclose(rotator.ray(320, 240), [1, 0, 0])  # centre ray points at the viewer


@given(unit_vectors())
def test_constrained_points_are_unit_and_perpendicular(axis: np.ndarray) -> None:
    p = sphere_points(np.random.default_rng(1).uniform(-1.5, 1.5, (50, 2)))
    c = constrain_to_axis(p, axis)
    assert np.allclose(np.linalg.norm(c, axis=1), 1.0)
    assert np.allclose(c @ axis, 0.0, atol=1e-12)
