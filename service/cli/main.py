"""The ``arcball-render`` command line."""

from __future__ import annotations

import json
import math
import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated, NoReturn

import typer
from rich.console import Console
from rich.table import Table

from .. import __version__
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

__all__ = ["app"]

app = typer.Typer(
    name="arcball-render",
    help="Arcball drags → quaternion keyframes → USD animations → EXR frames.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

USAGE_ERROR = 2


class InterpolationChoice(StrEnum):
    slerp = "slerp"
    spline = "spline"


def fail(message: str) -> NoReturn:
    """Print one line on stderr and exit with status 2 (bad input)."""
    typer.echo(f"arcball-render: error: {message}", err=True)
    raise typer.Exit(USAGE_ERROR)


def _read_text(path: Path) -> str:
    if str(path) == "-":
        return sys.stdin.read()
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        fail(f"{path}: no such file")
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        fail(f"{path}: cannot read it ({exc.__class__.__name__})")


def _write_json(document: object, output: Path | None) -> None:
    text = json.dumps(document, indent=None, separators=(",", ":")) + "\n"
    if output is None:
        sys.stdout.write(text)
        return
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        partial = output.with_name(output.name + ".partial")
        partial.write_text(text, encoding="utf-8")
        partial.replace(output)
    except OSError as exc:
        fail(f"{output}: cannot write it ({exc.strerror or exc})")


def _print_summary(animation: Animation, source: str) -> None:
    console = Console()
    samples = animation.samples
    _, angles = axis_angle_from_quaternion(animation.frame_orientations)
    table = Table(title=f"{source}: {animation.mode} drag", show_header=False)
    table.add_row("duration", f"{animation.duration:.3f} s")
    if samples is not None:
        table.add_row("samples", f"{len(samples.times)}")
    table.add_row("keyframes", f"{len(animation.key_times)} ({animation.interpolation})")
    table.add_row(
        "max error",
        f"{math.degrees(animation.max_error):.4f}° (tolerance {math.degrees(animation.tolerance):g}°)",
    )
    table.add_row("frames", f"{len(animation.frame_times)} at {animation.fps:g} fps")
    table.add_row(
        "final orientation",
        "[" + ", ".join(f"{c:+.5f}" for c in animation.frame_orientations[-1]) + "]",
    )
    table.add_row("largest turn from rest", f"{math.degrees(float(angles.max())):.1f}°")
    console.print(table)


@app.command()
def keyframes(
    drag_path: Annotated[
        Path, typer.Argument(help="Drag-path JSON file, or - for standard input.")
    ],
    fps: Annotated[float, typer.Option(help="Frames per second.")] = DEFAULT_FPS,
    tolerance_deg: Annotated[
        float, typer.Option(help="Largest angle between any sample and the interpolated keyframes.")
    ] = DEFAULT_TOLERANCE_DEG,
    interpolation: Annotated[
        InterpolationChoice, typer.Option(help="slerp (as USD plays quatf samples) or a C² spline.")
    ] = InterpolationChoice.slerp,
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
    try:
        if euler is not None:
            check_sequence(euler)
        drag = parse_drag_path(_read_text(drag_path))
        animation = animation_from_drag(
            drag, fps=fps, tolerance_deg=tolerance_deg, interpolation=interpolation.value
        )
    except DragPathError as exc:
        fail(f"{drag_path}: {exc}")
    except ValueError as exc:
        fail(str(exc))
    if summary:
        _print_summary(animation, str(drag_path))
        return
    _write_json(animation_document(animation, euler=euler, matrix=matrix, samples=samples), output)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"arcball-render {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Arcball drags → quaternion keyframes → USD animations → EXR frames."""
