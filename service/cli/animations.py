"""Commands that write an animation of a scene, then render it: ``turntable``, ``orbit``,
``views`` and ``make`` (the whole main job)."""

from __future__ import annotations

import base64
import hashlib
import json
from dataclasses import replace
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from pxr import Usd
from pydantic import ValidationError

from ..analysis.compare import (
    COMPARISON_SHEET,
    comparison_frames,
    render_comparison,
    write_comparison_usds,
)
from ..jobs.cameras import ViewsSpec
from ..motion import DEFAULT_FPS, DEFAULT_TOLERANCE_DEG, parse_drag_path, turntable_animation
from ..motion.orbits import orbit_directions
from ..render import RenderOptions
from ..usd import write_orbit, write_views
from .common import (
    DragPathArgument,
    Fps,
    InterpolationChoice,
    InterpolationOption,
    LimitsOption,
    OutputFolder,
    ToleranceDeg,
    fail,
    first_problem,
    read_bytes,
    read_limits,
    read_text,
)
from .keyframes import animation_from_file
from .options import RenderFlags, with_render_flags
from .render import render_stage
from .usd import FormatOption, SceneOption, scene_or_exit, with_format, write_usd

__all__ = ["make", "orbit", "turntable", "views"]

UsdOnly = Annotated[
    bool, typer.Option("--usd-only", help="Write the USD animation, render nothing.")
]
Ground = Annotated[
    bool, typer.Option("--ground", help="Keep the scene's ground (left out by default).")
]


def _render_frames(usd: Path, output: Path, options: RenderOptions, preview: bool) -> None:
    """Every frame of the animation a command has just written to ``usd``, into
    ``output / "frames"``."""
    render_stage(Usd.Stage.Open(str(usd)), output / "frames", options, None, preview)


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


CameraMotion = Annotated[
    bool,
    typer.Option(
        "--camera-motion",
        help="Move the camera instead of the model (model and lights still, no ground), "
        "so that arcball-render dataset can export the frames.",
    ),
]


@with_render_flags()
def turntable(
    scene: SceneOption = "gnomon",
    frames: Annotated[int, typer.Option(min=1, max=100_000, help="Frames in the turn.")] = 48,
    axis: Annotated[str, typer.Option(help="World axis: x, y, z, -y … or ax,ay,az.")] = "y",
    degrees: Annotated[float, typer.Option(help="Turn over all the frames.")] = 360.0,
    fps: Fps = DEFAULT_FPS,
    output: OutputFolder = Path("out"),
    file_format: FormatOption = None,
    usd_only: UsdOnly = False,
    camera_motion: CameraMotion = False,
    *,
    flags: RenderFlags,
) -> None:
    """Write a turntable of a scene as a USD animation and render it (OUT/animation.usda, OUT/frames/)."""
    options = None if usd_only else flags.options()
    target = scene_or_exit(scene)
    try:
        animation = turntable_animation(frames=frames, axis=_axis(axis), degrees=degrees, fps=fps)
    except ValueError as exc:
        fail(str(exc))
    provenance = {"turntable": f"{frames} frames, {degrees:g}° about {axis}"}
    usd = write_usd(
        animation,
        target,
        with_format(output / "animation.usda", file_format),
        "orient",
        provenance,
        camera_motion,
    )
    if options is not None:
        _render_frames(usd, output, options, flags.preview)


@with_render_flags()
def orbit(
    scene: SceneOption = "gnomon",
    pattern: Annotated[
        str, typer.Option(help="fibonacci, hemisphere, random, spiral or ring.")
    ] = "fibonacci",
    views: Annotated[int, typer.Option(min=1, max=100_000, help="Viewpoints, one a frame.")] = 50,
    seed: Annotated[int, typer.Option(help="For the random pattern.")] = 0,
    elevation: Annotated[
        str, typer.Option(help="The band of elevations in degrees: LOWEST,HIGHEST.")
    ] = "-90,90",
    roll: Annotated[float, typer.Option(help="Each camera's roll, degrees.")] = 0.0,
    ground: Ground = False,
    fps: Fps = DEFAULT_FPS,
    output: OutputFolder = Path("out"),
    usd_only: UsdOnly = False,
    *,
    flags: RenderFlags,
) -> None:
    """Orbit the camera around a still scene, one viewpoint a frame (OUT/animation.usda,
    OUT/frames/)."""
    options = None if usd_only else flags.options()
    target = scene_or_exit(scene)
    try:
        low, high = (float(v) for v in elevation.split(","))
        directions = orbit_directions(
            pattern,  # type: ignore[arg-type]
            views,
            seed=seed,
            elevation_deg=(low, high),
        )
    except ValueError as exc:
        fail(f"--pattern {pattern} --elevation {elevation}: {exc}")
    try:
        written = write_orbit(
            directions, target, output / "animation.usda", fps=fps, roll_deg=roll, ground=ground,
            provenance={"pattern": pattern, "seed": seed, "elevation_deg": f"{low:g},{high:g}"},
        )  # fmt: skip
    except ValueError as exc:
        fail(str(exc))
    typer.echo(f"wrote {written.path} ({views} views of scene {target.name})")
    if options is not None:
        _render_frames(written.path, output, options, flags.preview)


def _cameras_body(path: Path) -> dict[str, object]:
    """The ``views`` of a job from a file: a COLMAP folder (binary where it has both), a
    nerfstudio transforms.json, or a JSON of matrices (``width``, ``height``, ``cameras``)."""
    if path.is_dir():
        model = next((f for f in (path, path / "sparse" / "0", path / "colmap")
                      if (f / "images.bin").is_file() or (f / "images.txt").is_file()), None)  # fmt: skip
        if model is None:
            fail(f"{path}: no COLMAP model (cameras and images, .bin or .txt) in it")
        if (model / "images.bin").is_file():
            files = {"cameras_bin": read_bytes(model / "cameras.bin"),
                     "images_bin": read_bytes(model / "images.bin")}  # fmt: skip
            encoded = {k: base64.b64encode(v).decode() for k, v in files.items()}
            return {"colmap": encoded}
        text = {name: read_text(model / f"{name}.txt") for name in ("cameras", "images")}
        return {"colmap": text}
    try:
        document = json.loads(read_text(path))
    except json.JSONDecodeError as exc:
        fail(f"{path}: not JSON ({exc})")
    kind = "matrices" if isinstance(document, dict) and "cameras" in document else "nerfstudio"
    return {kind: document}


@with_render_flags(width=0, height=0)
def views(
    cameras: Annotated[
        Path,
        typer.Argument(help="A transforms.json, a COLMAP model's folder, or a JSON of matrices."),
    ],
    scene: SceneOption = "gnomon",
    ground: Ground = False,
    fps: Fps = DEFAULT_FPS,
    output: OutputFolder = Path("out"),
    usd_only: UsdOnly = False,
    *,
    flags: RenderFlags,
) -> None:
    """Render exactly the given cameras, one a frame, of a still scene (OUT/animation.usda,
    OUT/frames/); width and height 0: the cameras' own size."""
    try:
        spec = ViewsSpec.model_validate(_cameras_body(cameras))
        given = spec.views
        size = (flags.width or given.width, flags.height or given.height)
        chosen = given.scaled(*size)
    except ValidationError as exc:
        fail(f"{cameras}: {first_problem(exc)}")
    except ValueError as exc:
        fail(f"{cameras}: {exc}")
    options = None if usd_only else replace(flags, width=size[0], height=size[1]).options()
    target = scene_or_exit(scene)
    try:
        written = write_views(
            chosen.camera_to_world, chosen.focal, chosen.principal, size, target,
            output / "animation.usda", fps=fps, ground=ground,
            provenance={"cameras": str(cameras)},
        )  # fmt: skip
    except ValueError as exc:
        fail(str(exc))
    typer.echo(f"wrote {written.path} ({len(chosen)} views of scene {target.name})")
    if options is not None:
        _render_frames(written.path, output, options, flags.preview)


@with_render_flags(png=True, preview=True)
def make(
    drag_path: DragPathArgument,
    scene: SceneOption = "gnomon",
    output: OutputFolder = Path("out"),
    fps: Fps = DEFAULT_FPS,
    tolerance_deg: ToleranceDeg = DEFAULT_TOLERANCE_DEG,
    interpolation: InterpolationOption = InterpolationChoice.slerp,
    camera_motion: CameraMotion = False,
    compare_modes: Annotated[
        bool,
        typer.Option(
            "--compare-modes",
            help="Also render the drag under every mapping at thumbnail size: "
            "OUT/compare-modes.png, one row per mapping.",
        ),
    ] = False,
    limits: LimitsOption = None,
    *,
    flags: RenderFlags,
) -> None:
    """The whole main job: drag → keyframes → USD → EXR frames → previews (OUT/)."""
    options = flags.options()
    target = scene_or_exit(scene)
    animation, text = animation_from_file(
        drag_path, fps, tolerance_deg, interpolation, read_limits(limits)
    )
    provenance = {"drag_sha256": hashlib.sha256(text.encode("utf-8")).hexdigest()}
    usd = write_usd(
        animation, target, output / "animation.usda", "orient", provenance, camera_motion
    )
    _render_frames(usd, output, options, flags.preview)
    if compare_modes:
        write_comparison_usds(
            parse_drag_path(text), target, output, fps=fps, tolerance_deg=tolerance_deg,
            interpolation=interpolation.value, pivot="center",
        )  # fmt: skip
        frames = comparison_frames(len(animation.frame_times))
        sheet = render_comparison(output, frames, options, output / COMPARISON_SHEET)
        typer.echo(f"wrote {sheet} ({len(frames)} frames under each mapping)")
