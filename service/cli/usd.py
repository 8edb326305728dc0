"""USD commands: ``animate``, ``turntable``, ``validate``, ``scenes``."""

from __future__ import annotations

import hashlib
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer
from pxr import Usd
from rich.console import Console
from rich.table import Table

from ..motion import DEFAULT_FPS, DEFAULT_TOLERANCE_DEG, Animation
from ..usd import (
    ROTATION_OPS,
    Scene,
    SceneError,
    UsdWriteError,
    resolve_scene,
    shipped_scenes,
    validate_stage,
    validation_errors,
    write_animation,
)
from .common import (
    DragPathArgument,
    Fps,
    InterpolationChoice,
    InterpolationOption,
    LimitsOption,
    ToleranceDeg,
    fail,
    read_limits,
    stage_or_exit,
)
from .keyframes import animation_from_file

__all__ = [
    "FormatOption",
    "SceneOption",
    "animate",
    "scenes",
    "validate",
    "with_format",
    "write_usd",
]

RotationOpChoice = StrEnum("RotationOpChoice", {op: op for op in ROTATION_OPS})  # type: ignore[misc]


class FormatChoice(StrEnum):
    usda = "usda"
    usdc = "usdc"


SceneOption = Annotated[
    str,
    typer.Option(
        "--scene",
        help="A shipped scene's name or the path of a USD file; FILE#/PRIM turns that prim alone.",
    ),
]
FormatOption = Annotated[
    FormatChoice | None,
    typer.Option("--format", help="usda (text) or usdc (binary); default from the file name."),
]


def scene_or_exit(spec: str) -> Scene:
    try:
        return resolve_scene(spec)
    except SceneError as exc:
        fail(str(exc))


def write_usd(
    animation: Animation,
    scene: Scene,
    output: Path,
    rotation_op: str,
    provenance: dict[str, str],
    camera_motion: bool = False,
) -> Path:
    """Write the animation, print a summary line (and warnings); exit 2 if it cannot be written."""
    try:
        written = write_animation(
            animation,
            scene,
            output,
            rotation_op=rotation_op,
            provenance=provenance,
            camera_motion=camera_motion,
        )
    except (UsdWriteError, SceneError) as exc:
        fail(str(exc))
    for warning in written.warnings:
        typer.echo(f"arcball-render: warning: {warning}", err=True)
    errors = validation_errors(Usd.Stage.Open(str(written.path)))
    typer.echo(
        f"wrote {written.path} ({written.time_samples} time samples, {len(animation.frame_times)} frames, "
        f"scene {scene.name}, {len(errors)} validation errors)"
    )
    return written.path


def with_format(output: Path, file_format: FormatChoice | None) -> Path:
    return output if file_format is None else output.with_suffix(f".{file_format.value}")


def animate(
    drag_path: DragPathArgument,
    scene: SceneOption = "gnomon",
    output: Annotated[Path, typer.Option("--output", "-o", help="The USD file to write.")] = Path(
        "out/animation.usda"
    ),
    fps: Fps = DEFAULT_FPS,
    tolerance_deg: ToleranceDeg = DEFAULT_TOLERANCE_DEG,
    interpolation: InterpolationOption = InterpolationChoice.slerp,
    file_format: FormatOption = None,
    rotation_op: Annotated[
        RotationOpChoice, typer.Option(help="Quaternion keys (orient) or per-frame Euler curves.")
    ] = RotationOpChoice.orient,  # type: ignore[attr-defined]
    limits: LimitsOption = None,
) -> None:
    """Write a drag path's motion as a USD animation of a scene."""
    target = scene_or_exit(scene)
    animation, text = animation_from_file(
        drag_path, fps, tolerance_deg, interpolation, read_limits(limits)
    )
    provenance = {"drag_sha256": hashlib.sha256(text.encode("utf-8")).hexdigest()}
    write_usd(animation, target, with_format(output, file_format), rotation_op.value, provenance)


def validate(
    usd_file: Annotated[Path, typer.Argument(help="A USD file.")],
) -> None:
    """Check a USD file with OpenUSD's validators; exit 1 if any reports an error."""
    problems = validate_stage(stage_or_exit(usd_file))
    for problem in problems:
        typer.echo(str(problem))
    errors = sum(p.severity == "error" for p in problems)
    typer.echo(f"{usd_file}: {errors} errors, {len(problems) - errors} warnings and notes")
    if errors:
        raise typer.Exit(1)


def scenes() -> None:
    """List the shipped scenes."""
    table = Table(title="scenes")
    for column in ("name", "description", "triangles", "bounds (m)"):
        table.add_column(column)
    for name, scene in shipped_scenes().items():
        low, high = scene.bounds()
        bounds = " … ".join("(" + ", ".join(f"{c:+.2f}" for c in v) + ")" for v in (low, high))
        table.add_row(name, scene.description, str(scene.triangle_count()), bounds)
    Console(width=160).print(table)
