"""USD commands: ``animate``, ``turntable``, ``validate``, ``scenes``."""

from __future__ import annotations

import hashlib
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from pxr import Sdf, Tf, Usd
from rich.console import Console
from rich.table import Table

from ..motion import DEFAULT_FPS, DEFAULT_TOLERANCE_DEG, Animation, turntable_animation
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
from .common import Fps, InterpolationChoice, InterpolationOption, ToleranceDeg, fail
from .keyframes import animation_from_file

__all__ = ["animate", "scenes", "turntable", "validate"]

RotationOpChoice = StrEnum("RotationOpChoice", {op: op for op in ROTATION_OPS})  # type: ignore[misc]


class FormatChoice(StrEnum):
    usda = "usda"
    usdc = "usdc"


SceneOption = Annotated[
    str, typer.Option("--scene", help="A shipped scene's name or the path of a USD file.")
]
FormatOption = Annotated[
    FormatChoice | None,
    typer.Option("--format", help="usda (text) or usdc (binary); default from the file name."),
]


def _scene(spec: str) -> Scene:
    try:
        return resolve_scene(spec)
    except SceneError as exc:
        fail(str(exc))


def _write(
    animation: Animation, scene: Scene, output: Path, rotation_op: str, provenance: dict[str, str]
) -> None:
    try:
        written = write_animation(
            animation, scene, output, rotation_op=rotation_op, provenance=provenance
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


def _with_format(output: Path, file_format: FormatChoice | None) -> Path:
    return output if file_format is None else output.with_suffix(f".{file_format.value}")


def animate(
    drag_path: Annotated[
        Path, typer.Argument(help="Drag-path JSON file, or - for standard input.")
    ],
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
) -> None:
    """Write a drag path's motion as a USD animation of a scene."""
    target = _scene(scene)
    animation, text = animation_from_file(drag_path, fps, tolerance_deg, interpolation)
    provenance = {"drag_sha256": hashlib.sha256(text.encode("utf-8")).hexdigest()}
    _write(animation, target, _with_format(output, file_format), rotation_op.value, provenance)


def _axis(text: str) -> tuple[float, float, float]:
    named = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
    sign, name = (-1.0, text[1:]) if text.startswith("-") else (1.0, text)
    if name.lower() in named:
        x, y, z = named[name.lower()]
        return sign * x, sign * y, sign * z
    try:
        x, y, z = (float(c) for c in text.split(","))
    except ValueError:
        fail(f"--axis {text!r}: use x, y, z (optionally -x …) or three numbers such as 0,1,0")
    if not np.all(np.isfinite([x, y, z])) or not any((x, y, z)):
        fail(f"--axis {text!r}: the axis must be finite and not zero")
    return x, y, z


def turntable(
    scene: SceneOption = "gnomon",
    frames: Annotated[int, typer.Option(min=1, max=100_000, help="Frames in the turn.")] = 48,
    axis: Annotated[str, typer.Option(help="World axis: x, y, z, -y … or ax,ay,az.")] = "y",
    degrees: Annotated[float, typer.Option(help="Turn over all the frames.")] = 360.0,
    fps: Fps = DEFAULT_FPS,
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder to write into.")] = Path(
        "out"
    ),
    file_format: FormatOption = None,
    usd_only: Annotated[
        bool, typer.Option("--usd-only", help="Write the USD animation, render nothing.")
    ] = False,
) -> None:
    """Write a turntable of a scene as a USD animation."""
    if not usd_only:
        fail("rendering is not available yet: pass --usd-only to write the USD animation")
    target = _scene(scene)
    try:
        animation = turntable_animation(frames=frames, axis=_axis(axis), degrees=degrees, fps=fps)
    except ValueError as exc:
        fail(str(exc))
    provenance = {"turntable": f"{frames} frames, {degrees:g}° about {axis}"}
    file = _with_format(output / "animation.usda", file_format)
    _write(animation, target, file, "orient", provenance)


def validate(
    usd_file: Annotated[Path, typer.Argument(help="A USD file.")],
) -> None:
    """Check a USD file with OpenUSD's validators; exit 1 if any reports an error."""
    if not usd_file.is_file():
        fail(f"{usd_file}: no such file")
    try:
        layer = Sdf.Layer.FindOrOpen(str(usd_file.resolve()))
    except Tf.ErrorException:
        layer = None
    if layer is None:
        fail(f"{usd_file}: not a USD file")
    problems = validate_stage(Usd.Stage.Open(layer))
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
