"""A drag's analysis as a report folder: plots (PNG and SVG), the numbers, and index.html.

matplotlib draws off-screen (its Agg backend), so this needs no display.
"""

from __future__ import annotations

import html
import io
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..motion import DragPath
from ..rotation import MODES, Mode, angle_between
from ..rotation.arcball import ball_coordinates
from ..rotation.quaternion import Array, quaternion_conjugate, quaternion_multiply
from .metrics import DragAnalysis, StrokeAnalysis, analyze_drag, replayed, step_angles

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["PLOTS", "PLOT_POINTS", "report_page", "write_report"]

#: The plots of a report, by file stem, with their captions.
PLOTS = {
    "orientation": "Rotation from the start, and angular speed, over time, under each mapping",
    "cursor": "The cursor's path over the ball, coloured by its speed",
    "axes": "The instantaneous rotation axes on the sphere (front hemisphere seen from the "
    "viewer; hollow: the back), under each mapping",
}
#: Each mapping's replay of the drag: times (N,) and orientations (N, 4).
Series = dict[Mode, tuple[Array, Array]]
_COLOURS = dict(zip(MODES, ("#1f77b4", "#d62728", "#2ca02c", "#9467bd"), strict=True))
#: Most points a plot draws of one series: a longer drag is thinned (after its numbers are
#: computed on every sample), so a 200 000-sample drag draws as fast as a short one.
PLOT_POINTS = 2000


def _thinned(count: int) -> slice:
    """Every k-th of ``count`` points, at most :data:`PLOT_POINTS` of them."""
    return slice(None, None, max(1, -(-count // PLOT_POINTS)))


def _orientation_plot(drag: DragPath, series: Series, figure: Figure) -> None:
    top, bottom = figure.subplots(2, 1, sharex=True)
    for mode, (t, q) in series.items():
        style = {"color": _COLOURS[mode], "label": mode, "lw": 2 if mode == drag.mode else 1}
        every = _thinned(len(t))
        top.plot(t[every], np.degrees(angle_between(q[:1], q[every])), **style)
        dt = np.diff(t)
        moving = dt > 0
        speed = np.degrees(step_angles(q)[moving] / dt[moving])
        every = _thinned(len(speed))
        bottom.plot(t[1:][moving][every], speed[every], **style)
    top.set_ylabel("rotation from the start (°)")
    bottom.set_ylabel("angular speed (°/s)")
    bottom.set_xlabel("time (s)")
    top.legend(loc="best", fontsize="small")


def _cursor_plot(drag: DragPath, series: Series, figure: Figure) -> None:
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle

    axes = figure.add_subplot()
    ball = drag.resolved_ball()
    for r, style in ((1.0, "-"), (1 / math.sqrt(2), ":")):
        axes.add_patch(Circle((0, 0), r, fill=False, ls=style, color="0.5"))
    lines = []
    for stroke in drag.strokes:
        samples = stroke.samples_array()
        p = ball_coordinates(samples[:, 1:], ball.center, ball.radius)
        dt = np.maximum(np.diff(samples[:, 0]), 1e-6)
        speed = np.linalg.norm(np.diff(samples[:, 1:], axis=0), axis=-1) / dt
        every = _thinned(len(p))
        p, speed = p[every], speed[every][: len(p[every]) - 1]
        segments = np.stack([p[:-1], p[1:]], axis=1)
        lines.append(LineCollection(list(segments), array=speed, cmap="viridis", lw=2))
        axes.plot(*p[0], "o", color="k", ms=4)
    for line in lines:
        axes.add_collection(line)
    if lines:
        figure.colorbar(lines[0], ax=axes, label="cursor speed (px/s)")
    axes.set_aspect("equal")
    axes.set_xlim(-1.3, 1.3)
    axes.set_ylim(-1.3, 1.3)
    axes.set_xlabel("ball x (radii)")
    axes.set_ylabel("ball y (radii)")


def _axes_plot(drag: DragPath, series: Series, figure: Figure) -> None:
    from matplotlib.patches import Circle

    axes = figure.add_subplot()
    axes.add_patch(Circle((0, 0), 1.0, fill=False, color="0.5"))
    for order, (mode, (_, q)) in enumerate(series.items()):
        relative = _step_axes(q)
        relative = relative[_thinned(len(relative))]
        size = 4 + 6 * (len(MODES) - 1 - order)  # where mappings agree, their dots nest
        if not len(relative):
            continue
        front = relative[:, 2] >= 0
        colour = _COLOURS[mode]
        x, y = relative[:, 0], relative[:, 1]
        axes.scatter(x[front], y[front], s=size, color=colour, label=mode)
        axes.scatter(x[~front], y[~front], s=size, facecolors="none", edgecolors=colour)
    axes.set_aspect("equal")
    axes.set_xlim(-1.1, 1.1)
    axes.set_ylim(-1.1, 1.1)
    axes.set_xlabel("axis x")
    axes.set_ylabel("axis y")
    if axes.collections:  # a drag that never turns has no axes to show
        axes.legend(loc="upper right", fontsize="small")


def _step_axes(q: Array) -> Array:
    """Unit axes of the steps ``q[k+1] q[k]⁻¹`` that turn at all, shape (M, 3)."""
    steps = quaternion_multiply(q[1:], quaternion_conjugate(q[:-1]))
    steps *= np.where(steps[:, :1] < 0.0, -1.0, 1.0)
    lengths = np.linalg.norm(steps[:, 1:], axis=-1)
    turning = lengths > 1e-9
    return steps[turning, 1:] / lengths[turning, None]


_DRAW = {"orientation": _orientation_plot, "cursor": _cursor_plot, "axes": _axes_plot}


def _figures(drag: DragPath) -> Iterator[tuple[str, Figure]]:
    """Each plot of :data:`PLOTS`, drawn off-screen."""
    from matplotlib.figure import Figure  # the object API needs no backend or pyplot state

    series = {mode: replayed(drag, mode) for mode in MODES}
    for name, draw in _DRAW.items():
        figure = Figure(figsize=(7, 6 if name == "orientation" else 5.5), layout="constrained")
        draw(drag, series, figure)
        yield name, figure


def write_report(drag: DragPath, folder: Path) -> DragAnalysis:
    """Write ``analysis.json``, each plot of :data:`PLOTS` as PNG and SVG, and ``index.html``
    that shows them with the numbers, into ``folder``; returns the analysis."""
    folder.mkdir(parents=True, exist_ok=True)
    analysis = analyze_drag(drag)
    (folder / "analysis.json").write_text(analysis.model_dump_json(indent=1), encoding="utf-8")
    for name, figure in _figures(drag):
        for suffix in (".png", ".svg"):
            figure.savefig(folder / f"{name}{suffix}", dpi=110)
    images = {name: f'<img src="{name}.svg" alt="{html.escape(PLOTS[name])}">' for name in PLOTS}
    links = {name: f' (<a href="{name}.png">PNG</a>)' for name in PLOTS}
    (folder / "index.html").write_text(_index(analysis, images, links), encoding="utf-8")
    return analysis


def report_page(drag: DragPath) -> str:
    """The report as one self-contained HTML page: its plots inline as SVG."""
    analysis = analyze_drag(drag)
    images = {}
    for name, figure in _figures(drag):
        svg = io.StringIO()
        figure.savefig(svg, format="svg")
        images[name] = "<svg" + svg.getvalue().split("<svg", 1)[1]  # no XML prologue
    return _index(analysis, images, dict.fromkeys(PLOTS, ""))


def _index(analysis: DragAnalysis, images: dict[str, str], links: dict[str, str]) -> str:
    """The report page: the plots (``images``: each one's HTML, and ``links`` after its
    caption), a table per stroke, the replays, and the raw numbers."""
    rows = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_cell(v))}</td>" for v in _stroke_row(s)) + "</tr>"
        for s in analysis.strokes
    )
    replays = "".join(
        f"<tr><td>{r.mode}</td><td>{r.angle_from_recorded_deg:.3f}</td>"
        f"<td>{r.rotation_deg:.2f}</td>"
        f"<td>{html.escape(', '.join(_cell(d) for d in r.closed_loop_drift_rad))}</td></tr>"
        for r in analysis.replays
    )
    figures = "".join(
        f"<figure>{images[name]}<figcaption>{html.escape(caption)}{links[name]}</figcaption>"
        "</figure>"
        for name, caption in PLOTS.items()
    )
    head = (
        "<th>stroke</th><th>s</th><th>path px</th><th>rotation °</th><th>°/px</th>"
        "<th>peak °/s</th><th>mean °/s</th><th>axis spread °</th><th>closed-loop drift rad</th>"
        "<th>rim crossings</th><th>constraint axis</th>"
    )
    numbers = html.escape(json.dumps(analysis.model_dump(), indent=1))
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>Drag analysis</title>
<style>body{{font:14px system-ui,sans-serif;margin:2em;max-width:70em}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:.2em .5em;text-align:right}}
figure{{margin:1em 0}}img{{max-width:100%}}</style></head><body>
<h1>Drag analysis ({analysis.mode}, {len(analysis.strokes)} strokes)</h1>
<p>{analysis.duration_s:.3f} s, {analysis.path_px:.1f} px of cursor travel,
{analysis.rotation_deg:.2f}° of rotation.</p>
<h2>Strokes</h2><table><tr>{head}</tr>{rows}</table>
<h2>The same drag under each mapping</h2>
<table><tr><th>mapping</th><th>final orientation's angle from the recorded one °</th>
<th>rotation °</th><th>closed-loop drift rad, per stroke</th></tr>{replays}</table>
<h2>Plots</h2>{figures}
<h2>All the numbers</h2><pre>{numbers}</pre>
</body></html>
"""


def _stroke_row(s: StrokeAnalysis) -> tuple[object, ...]:
    return (
        s.index,
        s.duration_s,
        s.path_px,
        s.rotation_deg,
        s.deg_per_px,
        s.peak_speed_deg_s,
        s.mean_speed_deg_s,
        s.axis_spread_deg,
        s.closed_loop_drift_rad,
        s.rim_crossings,
        s.constraint_axis,
    )


def _cell(value: object) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return "(" + ", ".join(_cell(v) for v in value) + ")"
    return str(value)
