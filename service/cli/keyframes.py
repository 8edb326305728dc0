"""``arcball-render keyframes``: a drag path to keyframes and frames, as JSON."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from ..jobs.admission import AdmissionError, Limits, admit_drag
from ..motion import (
    DEFAULT_FPS,
    DEFAULT_TOLERANCE_DEG,
    Animation,
    animation_document,
    animation_from_plan,
)
from ..rotation import axis_angle_from_quaternion, check_sequence
from .common import (
    DragPathArgument,
    Fps,
    InterpolationChoice,
    InterpolationOption,
    LimitsOption,
    ToleranceDeg,
    fail,
    read_limits,
    read_text,
    write_json,
)

__all__ = ["animation_from_file", "keyframes"]


def animation_from_file(
    drag_path: Path,
    fps: float,
    tolerance_deg: float,
    interpolation: InterpolationChoice,
    limits: Limits,
) -> tuple[Animation, str]:
    """Read, validate, price and animate a drag-path file; exit 2 on bad input or a limit.
    Returns the text too."""
    text = read_text(drag_path)
    try:
        plan, _ = admit_drag(text, fps=fps, tolerance_deg=tolerance_deg, limits=limits)
        animation = animation_from_plan(plan, fps=fps, interpolation=interpolation.value)
    except AdmissionError as exc:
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
    drag_path: DragPathArgument,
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
    limits: LimitsOption = None,
) -> None:
    """Turn a recorded drag path into orientation keyframes and frames (JSON)."""
    if euler is not None:
        try:
            check_sequence(euler)
        except ValueError as exc:
            fail(str(exc))
    animation, _ = animation_from_file(
        drag_path, fps, tolerance_deg, interpolation, read_limits(limits)
    )
    if summary:
        _print_summary(animation, str(drag_path))
        return
    write_json(animation_document(animation, euler=euler, matrix=matrix, samples=samples), output)
