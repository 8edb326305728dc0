"""``arcball-render analyze``: a recorded drag's numbers, under every mapping, and its plots."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..analysis import analyze_drag
from ..motion import parse_drag_path
from .common import DragPathArgument, LimitsOption, fail, read_limits, read_text, write_json

__all__ = ["analyze"]


def analyze(
    drag_path: DragPathArgument,
    output: Annotated[
        Path | None,
        typer.Option(
            "--output",
            "-o",
            help="Write a report folder: analysis.json, plots as PNG and SVG, index.html.",
        ),
    ] = None,
    limits: LimitsOption = None,
) -> None:
    """Measure a drag: per stroke its duration, cursor path, rotation, degrees per pixel,
    angular speed, axis spread, closed-loop drift and rim crossings; and the same drag
    replayed under every mapping. Prints the numbers as JSON."""
    text = read_text(drag_path)
    try:
        drag = parse_drag_path(text, max_samples=read_limits(limits).max_samples)
    except ValueError as exc:
        fail(f"{drag_path}: {exc}")
    if output is None:
        write_json(analyze_drag(drag).model_dump(), None)
        return
    from ..analysis.report import write_report

    analysis = write_report(drag, output)
    write_json(analysis.model_dump(), None)
    typer.echo(f"wrote the report to {output / 'index.html'}", err=True)
