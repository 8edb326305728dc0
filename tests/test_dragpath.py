"""Drag-path validation: every problem named by its path in the document."""

from __future__ import annotations

import copy
import json
from typing import Any

import pytest

from service.motion import DragPathError, parse_drag_path


def valid() -> dict[str, Any]:
    return {
        "viewport": {"width": 800, "height": 600},
        "strokes": [
            {
                "constraint": None,
                "samples": [[0.0, 400, 300], [0.016, 404, 298], [0.032, 410, 296]],
            },
            {"constraint": "view-y", "samples": [[0.5, 400, 300], [0.6, 380, 300]]},
        ],
    }


def with_change(path: str, value: Any) -> dict[str, Any]:
    doc = copy.deepcopy(valid())
    *parents, last = path.split("/")
    node: Any = doc
    for part in parents:
        node = node[int(part)] if part.isdigit() else node[part]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return doc


def problem(doc: Any, **kwargs: Any) -> str:
    with pytest.raises(DragPathError) as info:
        parse_drag_path(doc, **kwargs)
    return str(info.value)


def test_valid_document_and_defaults() -> None:
    drag = parse_drag_path(valid())
    assert drag.mode == "shoemake"
    assert drag.initial_orientation == (1.0, 0.0, 0.0, 0.0)
    ball = drag.resolved_ball()
    assert ball.center == (400.0, 300.0) and ball.radius == 300.0
    assert drag.sample_count() == 5


def test_json_text_and_bytes() -> None:
    text = json.dumps(valid())
    assert parse_drag_path(text) == parse_drag_path(text.encode()) == parse_drag_path(valid())


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("strokes/0/samples/1", [0.01, 404, 298], None),
        ("viewport/width", 0, "viewport.width: Input should be greater than or equal to 1"),
        ("viewport/height", -5, "viewport.height: Input should be greater than or equal to 1"),
        ("viewport/width", "wide", "viewport.width: Input should be a valid number"),
        ("mode", "trackball", "mode: unknown mode 'trackball'"),
        ("strokes/0/constraint", "view-w", "strokes[0].constraint: unknown constraint 'view-w'"),
        (
            "strokes/0/constraint",
            [0, 0, 0],
            "strokes[0].constraint: a constraint axis must not be the zero vector",
        ),
        ("strokes/0/constraint", [1, 2], "strokes[0].constraint: must be null, an axis"),
        ("strokes/0/samples", [], "strokes[0].samples: List should have at least 1 item"),
        ("strokes/0/samples/1", [0.01, 404], "strokes[0].samples[1][2]: missing value"),
        (
            "strokes/0/samples/2",
            [0.032, "x", 296],
            "strokes[0].samples[2][1]: Input should be a valid number",
        ),
        (
            "strokes/1/spin",
            {"deceleration_deg_s2": 0},
            "strokes[1].spin.deceleration_deg_s2: Input should be greater than 0",
        ),
        ("initial_orientation", [2, 0, 0, 0], "initial_orientation: must be a unit quaternion"),
        ("view_orientation", [1, 0, 0], "view_orientation[3]: missing value"),
        ("extra", 1, "extra: unknown field"),
        (
            "ball",
            {"center": [1, 2], "radius": 0},
            "ball.radius: Input should be greater than or equal to 0.001",
        ),
        (
            "strokes/0/samples/2",
            [0.001, 410, 296],
            "strokes[0].samples[2][0]: time goes backwards (0.001 s after 0.016 s)",
        ),
        (
            "strokes/1/samples/0",
            [0.02, 400, 300],
            "strokes[1].samples[0][0]: time goes backwards (0.02 s after 0.032 s)",
        ),
    ],
)
def test_bad_values_are_named(path: str, value: Any, message: str | None) -> None:
    doc = with_change(path, value)
    if message is None:
        parse_drag_path(doc)
        return
    assert problem(doc).startswith(message)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_sample_values(bad: float) -> None:
    doc = with_change("strokes/0/samples/1", [0.016, bad, 298])
    assert problem(doc).startswith("strokes[0].samples[1][1]: Input should be a finite number")


def test_nan_literal_in_json_text_is_refused() -> None:
    text = json.dumps(valid()).replace("404", "NaN", 1)
    assert "NaN is not a JSON number" in problem(text)


def test_malformed_json_and_wrong_top_level() -> None:
    assert problem('{"viewport": ').startswith("not valid JSON")
    assert problem("[1, 2]") == "a drag path must be a JSON object"
    assert problem({"strokes": []}).startswith("viewport: Field required")


def test_several_problems_are_all_kept() -> None:
    doc = with_change("viewport/width", 0)
    doc["mode"] = "nope"
    with pytest.raises(DragPathError) as info:
        parse_drag_path(doc)
    assert [p for p, _ in info.value.problems] == ["viewport.width", "mode"]
    assert str(info.value).endswith("(and 1 more problem)")


def test_sample_limit_is_configurable() -> None:
    assert problem(valid(), max_samples=4) == "strokes: 5 samples in all, more than the limit of 4"
    parse_drag_path(valid(), max_samples=5)


def test_equal_times_are_allowed() -> None:
    doc = with_change("strokes/0/samples/1", [0.0, 404, 298])
    samples = parse_drag_path(doc).strokes[0].samples_array()
    assert samples[0, 0] == samples[1, 0] == 0.0  # kept as sent, both at t = 0
    assert samples[1, 1:].tolist() == [404, 298]


def test_quaternions_are_normalised() -> None:
    doc = valid()
    doc["initial_orientation"] = [1.0005, 0, 0, 0]
    assert parse_drag_path(doc).initial_orientation == (1.0, 0.0, 0.0, 0.0)


def test_empty_strokes_are_a_still_drag() -> None:
    drag = parse_drag_path({"viewport": {"width": 10, "height": 10}, "strokes": []})
    assert drag.sample_count() == 0
