"""``arcball-render keyframes``: a drag path to keyframes and frames, as JSON."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from ..motion import (
    DEFAULT_FPS,
    DEFAULT_TOLERANCE_DEG,
    Animation,
    DragPathError,
    animation_document,
    animation_from_drag,
    parse_drag_path,
)
from ..rotation import axis_angle_from_quaternion, check_sequence
from .common import (
    Fps,
    InterpolationChoice,
    InterpolationOption,
    ToleranceDeg,
    fail,
    read_text,
    write_json,
)

__all__ = ["animation_from_file", "keyframes"]


def animation_from_file(
    drag_path: Path, fps: float, tolerance_deg: float, interpolation: InterpolationChoice
) -> tuple[Animation, str]:
    """Read, validate and animate a drag-path file; exit 2 on bad input. Returns the text too."""
    text = read_text(drag_path)
    try:
        drag = parse_drag_path(text)
        animation = animation_from_drag(
            drag, fps=fps, tolerance_deg=tolerance_deg, interpolation=interpolation.value
        )
    except DragPathError as exc:
        fail(f"{drag_path}: {exc}")
    except ValueError as exc:
        fail(str(exc))
    return animation, text


def _print_summary(animation: Animation, source: str) -> None:
    _, angles = axis_angle_from_quaternion(animation.frame_orientations)
    table = Table(title=f"{source}: {animation.mode} drag", show_header=False)
    table.add_row("duration", f"{animation.duration:.3f} s")
    if animation.samples is not None:
        table.add_row("samples", f"{len(animation.samples.times)}")
    table.add_row("keyframes", f"{len(animation.key_times)} ({animation.interpolation})")
    table.add_row(
        "max error",
        f"{math.degrees(animation.max_error):.4f}° (tolerance {math.degrees(animation.tolerance):g}°)",
    )
    table.add_row("frames", f"{len(animation.frame_times)} at {animation.fps:g} fps")
    final = ", ".join(f"{c:+.5f}" for c in animation.frame_orientations[-1])
    table.add_row("final orientation", f"[{final}]")
    table.add_row("largest turn from rest", f"{math.degrees(float(angles.max())):.1f}°")
    Console().print(table)


def keyframes(
    drag_path: Annotated[
        Path, typer.Argument(help="Drag-path JSON file, or - for standard input.")
    ],
    fps: Fps = DEFAULT_FPS,
    tolerance_deg: ToleranceDeg = DEFAULT_TOLERANCE_DEG,
    interpolation: InterpolationOption = InterpolationChoice.slerp,
    euler: Annotated[
        str | None,
        typer.Option(help="Add unwrapped Euler angles per frame in this sequence (e.g. YXZ, xyz)."),
    ] = None,
    matrix: Annotated[
        bool, typer.Option("--matrix", help="Add each frame's 4×4 rotation matrix.")
    ] = False,
    samples: Annotated[
        bool, typer.Option("--samples", help="Add the orientations before reduction.")
    ] = False,
    summary: Annotated[
        bool, typer.Option("--summary", help="Print a human summary instead of JSON.")
    ] = False,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="Write the JSON here.")
    ] = None,
) -> None:
    """Turn a recorded drag path into orientation keyframes and frames (JSON)."""
    if euler is not None:
        try:
            check_sequence(euler)
        except ValueError as exc:
            fail(str(exc))
    animation, _ = animation_from_file(drag_path, fps, tolerance_deg, interpolation)
    if summary:
        _print_summary(animation, str(drag_path))
        return
    write_json(animation_document(animation, euler=euler, matrix=matrix, samples=samples), output)
