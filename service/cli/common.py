"""What the command-line modules share: exiting on bad input, reading, writing, options."""

from __future__ import annotations

import json
import sys
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, NoReturn

import typer
from pydantic import ValidationError

if TYPE_CHECKING:
    from pxr import Usd

    from ..jobs.limits import Limits

__all__ = [
    "USAGE_ERROR",
    "Denoise",
    "DragPathArgument",
    "Fps",
    "InterpolationChoice",
    "InterpolationOption",
    "LimitsOption",
    "OutputFolder",
    "PresetOption",
    "Spp",
    "ToleranceDeg",
    "fail",
    "first_problem",
    "read_limits",
    "read_text",
    "stage_or_exit",
    "write_json",
]

USAGE_ERROR = 2


class InterpolationChoice(StrEnum):
    slerp = "slerp"
    spline = "spline"


Spp = Annotated[
    int | None, typer.Option(help="Samples per pixel (1 … 65536); default: the preset's.")
]

Denoise = Annotated[
    bool | None,
    typer.Option(
        "--denoise/--no-denoise",
        help="Denoise with Intel Open Image Denoise (CPU); default: the preset's.",
    ),
]

PresetOption = Annotated[
    str,
    typer.Option(
        help="draft (8 spp, denoised), preview (48 spp) or final (to 2 % noise, at most "
        "1 024 spp); --spp, --max-depth, --denoise and --noise win over it."
    ),
]
Fps = Annotated[float, typer.Option(help="Frames per second.")]
ToleranceDeg = Annotated[
    float, typer.Option(help="Largest angle between any sample and the interpolated keyframes.")
]
InterpolationOption = Annotated[
    InterpolationChoice, typer.Option(help="slerp (as USD plays quatf samples) or a C² spline.")
]
OutputFolder = Annotated[Path, typer.Option("--output", "-o", help="Folder to write into.")]
DragPathArgument = Annotated[
    Path, typer.Argument(help="Drag-path JSON file, or - for standard input.")
]
LimitsOption = Annotated[
    Path | None,
    typer.Option(help="A JSON file overriding any of the limits (see GET /v1/limits)."),
]


def fail(message: str) -> NoReturn:
    """Print one line on stderr and exit with status 2 (bad input)."""
    typer.echo(f"arcball-render: error: {message}", err=True)
    raise typer.Exit(USAGE_ERROR)


def stage_or_exit(path: Path) -> Usd.Stage:
    """Open a USD file; exit 2 when it is missing or not USD."""
    from pxr import Sdf, Tf, Usd  # here: the commands that read no USD do not load it

    if not path.is_file():
        fail(f"{path}: no such file")
    try:
        layer = Sdf.Layer.FindOrOpen(str(path.resolve()))
    except Tf.ErrorException:
        layer = None
    if layer is None:
        fail(f"{path}: not a USD file")
    return Usd.Stage.Open(layer)


def read_bytes(path: Path) -> bytes:
    """A file's bytes, or standard input's for ``-``; a missing or unreadable file fails."""
    if str(path) == "-":
        return sys.stdin.buffer.read()
    try:
        return path.read_bytes()
    except FileNotFoundError:
        fail(f"{path}: no such file")
    except (IsADirectoryError, PermissionError) as exc:
        fail(f"{path}: cannot read it ({exc.__class__.__name__})")


def read_text(path: Path) -> str:
    try:
        return read_bytes(path).decode("utf-8")
    except UnicodeDecodeError:
        fail(f"{path}: not UTF-8 text")


def write_json(document: object, output: Path | None) -> None:
    """Print compact JSON, or write it whole to ``output`` (temporary name, then rename)."""
    text = json.dumps(document, separators=(",", ":")) + "\n"
    if output is None:
        sys.stdout.write(text)
        return
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        partial = output.with_name(f".{output.name}.partial")
        partial.write_text(text, encoding="utf-8")
        partial.replace(output)
    except OSError as exc:
        fail(f"{output}: cannot write it ({exc.strerror or exc})")


def read_limits(path: Path | None) -> Limits:
    """The limits in a JSON file (any of the fields of :class:`Limits`), or the defaults."""
    from ..jobs.limits import Limits  # here: rendering a stage reads no limits

    if path is None:
        return Limits()
    try:
        return Limits.model_validate_json(read_text(path))
    except ValidationError as exc:
        fail(f"{path}: {first_problem(exc)}")


def first_problem(exc: ValidationError) -> str:
    """A model's first validation error as ``field.path: message``."""
    first = exc.errors()[0]
    return f"{'.'.join(map(str, first['loc'])) or 'body'}: {first['msg']}"
