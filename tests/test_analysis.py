"""Drag analysis: its numbers against the arcball's geometry, and its report."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from service.analysis import analyze_drag
from service.analysis.report import PLOTS, report_page
from service.motion import parse_drag_path

from .helpers import ROOT, cli

RADIUS = 300.0  # the ball of an 800 × 600 viewport


def straight(dx: float, samples: int = 200, **stroke: Any) -> dict[str, Any]:
    """A drag from the ball's centre ``dx`` pixels to the right, at 100 samples a second."""
    t = np.arange(samples) / 100.0
    x = 400.0 + dx * np.arange(samples) / (samples - 1)
    points = np.column_stack([t, x, np.full(samples, 300.0)]).tolist()
    return {"viewport": {"width": 800, "height": 600}, "strokes": [{"samples": points, **stroke}]}


def analysed(document: dict[str, Any], mode: str = "shoemake") -> Any:
    return analyze_drag(parse_drag_path({**document, "mode": mode}))


def test_a_closed_loop_leaves_no_rotation_under_shoemake_and_some_under_the_sphere() -> None:
    analysis = analyze_drag(parse_drag_path((ROOT / "examples" / "closed-loop.json").read_text()))
    (stroke,) = analysis.strokes
    assert stroke.closed and stroke.closed_loop_drift_rad is not None
    assert stroke.closed_loop_drift_rad < 1e-9 and stroke.rotation_deg > 100
    drift = {r.mode: r.closed_loop_drift_rad[0] for r in analysis.replays}
    assert drift["shoemake"] < 1e-9 and drift["holroyd"] < 1e-9
    assert drift["sphere"] is not None and drift["sphere"] > 0.1  # rad: path-dependent
    angles = {r.mode: r.angle_from_recorded_deg for r in analysis.replays}
    assert angles["shoemake"] == 0.0
    assert angles["sphere"] == pytest.approx(math.degrees(drift["sphere"]), rel=1e-6)


@pytest.mark.parametrize(("mode", "arcs"), [("shoemake", 2.0), ("sphere", 1.0)])
def test_a_straight_drag_turns_by_the_arc_it_sweeps(mode: str, arcs: float) -> None:
    dx = 150.0
    (stroke,) = analysed(straight(dx), mode).strokes
    arc = math.degrees(math.asin(dx / RADIUS))
    assert stroke.net_rotation_deg == pytest.approx(arcs * arc, rel=1e-9)
    assert stroke.rotation_deg == pytest.approx(stroke.net_rotation_deg, rel=1e-9)
    assert stroke.path_px == pytest.approx(dx)
    assert stroke.deg_per_px == pytest.approx(arcs * arc / dx)
    assert stroke.duration_s == pytest.approx(1.99)
    assert stroke.axis_spread_deg == pytest.approx(0.0, abs=1e-6)  # always about view y
    assert not stroke.closed and stroke.closed_loop_drift_rad is None
    assert stroke.peak_speed_deg_s >= stroke.mean_speed_deg_s > 0


def test_rim_crossings_are_where_each_mapping_changes_its_rule() -> None:
    out = analysed(straight(1.2 * RADIUS))  # from the centre past the rim
    assert out.strokes[0].rim_crossings == 1
    bell = analysed(straight(0.8 * RADIUS), "bell")  # past Bell's 1/√2, inside the rim
    assert bell.strokes[0].rim_crossings == 1
    assert analysed(straight(0.8 * RADIUS)).strokes[0].rim_crossings == 0


def test_a_constrained_stroke_names_its_axis_and_keeps_to_it() -> None:
    (stroke,) = analysed(straight(200.0, constraint="view-y")).strokes
    assert stroke.constraint_axis == [0.0, 1.0, 0.0]
    assert stroke.axis_spread_deg == pytest.approx(0.0, abs=1e-6)


def test_the_report_has_its_plots_and_the_numbers(tmp_path: Path) -> None:
    drag = ROOT / "examples" / "closed-loop.json"
    result = cli("analyze", str(drag), "-o", str(tmp_path / "report"))
    assert result.returncode == 0, result.stderr
    printed = json.loads(result.stdout)
    report = tmp_path / "report"
    assert json.loads((report / "analysis.json").read_text()) == printed
    for name in PLOTS:
        assert (report / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
        assert b"<svg" in (report / f"{name}.svg").read_bytes()[:500]
    page = (report / "index.html").read_text()
    assert all(f'src="{name}.svg"' in page for name in PLOTS) and "closed-loop drift" in page
    refused = cli("analyze", str(ROOT / "examples" / "missing.json"))
    assert refused.returncode == 2 and "no such file" in refused.stderr


def test_a_drag_without_strokes_or_with_one_sample_measures_as_nothing() -> None:
    empty = analyze_drag(parse_drag_path({"viewport": {"width": 1.0, "height": 1.0}}))
    assert empty.strokes == [] and empty.duration_s == 0.0 and empty.rotation_deg == 0.0
    assert [r.final_orientation for r in empty.replays] == [[1.0, 0.0, 0.0, 0.0]] * 4
    one_sample = {
        "viewport": {"width": 800, "height": 600},
        "strokes": [{"samples": [[0, 400, 300]]}],
    }
    (still,) = analysed(one_sample).strokes
    assert (still.rotation_deg, still.path_px, still.deg_per_px) == (0.0, 0.0, None)
    assert report_page(parse_drag_path({"viewport": {"width": 8, "height": 8}})).count("<svg") == 3
