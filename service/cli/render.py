"""The ``render`` command: a USD animation's frames; and the rendering every command that
writes an animation ends with (:mod:`.animations`).

It imports only what rendering a stage needs (no drag analysis, keyframe reduction, USD
writer or job models), which starts the command 0.6 s sooner than beside the commands that
write animations.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from pxr import Usd
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from ..render import RenderOptions, frame_count, parse_frame_range, render_animation
from .common import fail, stage_or_exit
from .options import RenderFlags, with_render_flags

__all__ = ["render", "render_stage"]


def render_stage(
    stage: Usd.Stage, folder: Path, options: RenderOptions, frames: str | None, preview: bool
) -> None:
    """Render ``frames`` (a range such as ``0-47``; None: all) of ``stage`` into ``folder``
    under a progress bar, then print the warnings, what was not rendered and one summary line."""
    try:
        indices = parse_frame_range(frames, frame_count(stage))
    except ValueError as exc:
        fail(str(exc))
    columns = (TextColumn("rendering"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, transient=True) as bar, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        task = bar.add_task("frames", total=len(indices))
        try:
            result = render_animation(
                stage,
                folder,
                options,
                indices,
                preview=preview,
                progress=lambda done, _: bar.update(task, completed=done),
            )
        except ValueError as exc:
            fail(str(exc))
    for warning in caught:
        typer.echo(f"arcball-render: warning: {warning.message}", err=True)
    for line in result.report:
        typer.echo(f"arcball-render: not rendered: {line}", err=True)
    seconds = np.mean(
        [f.render_seconds for f in result.frames[1:]] or [result.frames[0].render_seconds]
    )
    typer.echo(
        f"wrote {len(result.frames)} frames to {folder} ({options.width}x{options.height}, {options.samples} spp, "
        f"{result.variant}, {seconds:.2f} s a frame)"
    )


@with_render_flags()
def render(
    animation: Annotated[Path, typer.Argument(help="A USD file with time-sampled transforms.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for the frames.")] = Path(
        "frames"
    ),
    frames: Annotated[
        str | None, typer.Option(help="Frames to render: 0-47, 5 or 0,3,10-12 (default all).")
    ] = None,
    *,
    flags: RenderFlags,
) -> None:
    """Render a USD animation to EXR frames with Mitsuba 3 on the CPU."""
    options = flags.options()  # a bad option is told before a missing file
    render_stage(stage_or_exit(animation), output, options, frames, flags.preview)
