"""The same drag under every mapping, rendered side by side: a contact sheet with one row per
mapping, the same frames in each column.

Each mapping's animation is written as a USD of its own beside the job's
(``compare-MODE.usda``, sharing its ``scenes/`` copy) and rendered at thumbnail size, which is
all a sheet shows.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from pxr import Usd

from .. import render
from ..motion import DragPath, animation_from_drag
from ..render.options import RenderOptions
from ..render.output import THUMBNAIL_SIZE, read_png, sheet_indices, write_contact_sheet
from ..rotation import MODES
from ..rotation.interpolation import Interpolation
from ..usd import Scene, write_animation

__all__ = [
    "COMPARISON_COLUMNS",
    "COMPARISON_SHEET",
    "comparison_frames",
    "comparison_options",
    "comparison_usd",
    "render_comparison",
    "write_comparison_usds",
]

#: Frames in each row of the sheet (evenly spaced over the drag, the first and last among them).
COMPARISON_COLUMNS = 8
COMPARISON_SHEET = "compare-modes.png"


def comparison_usd(mode: str) -> str:
    """The file name of ``mode``'s animation, beside the job's ``animation.usda``."""
    return f"compare-{mode}.usda"


def comparison_frames(frames: int) -> list[int]:
    """The frames each row shows: all of them, or :data:`COMPARISON_COLUMNS` evenly spaced."""
    return sheet_indices(frames, COMPARISON_COLUMNS)


def comparison_options(options: RenderOptions) -> RenderOptions:
    """The job's settings at thumbnail size, with neither AOVs nor PNGs: only the sheet is
    kept."""
    scale = min(1.0, THUMBNAIL_SIZE / max(options.width, options.height))
    return replace(
        options,
        width=max(1, math.floor(options.width * scale)),
        height=max(1, math.floor(options.height * scale)),
        aovs=(),
        png=False,
    )


def write_comparison_usds(
    drag: DragPath,
    scene: Scene,
    folder: Path,
    *,
    fps: float,
    tolerance_deg: float,
    interpolation: Interpolation,
    pivot: str,
) -> list[Path]:
    """``compare-MODE.usda`` in ``folder`` for every mapping, the drag replayed under each."""
    written = []
    for mode in MODES:
        animation = animation_from_drag(
            drag.model_copy(update={"mode": mode}),
            fps=fps,
            tolerance_deg=tolerance_deg,
            interpolation=interpolation,
        )
        usd = folder / comparison_usd(mode)
        write_animation(animation, scene, usd, pivot=pivot, provenance={"compared_mode": mode})
        written.append(usd)
    return written


def render_comparison(
    folder: Path, frames: Sequence[int], options: RenderOptions, output: Path
) -> Path:
    """Render ``frames`` of each ``compare-MODE.usda`` in ``folder`` at thumbnail size and lay
    them out as ``output``: one row per mapping, labelled ``mode · frame``."""
    small = comparison_options(options)
    tiles, labels = [], []
    with tempfile.TemporaryDirectory(prefix="compare-", dir=output.parent) as scratch:
        for mode in MODES:
            stage = Usd.Stage.Open(str(folder / comparison_usd(mode)))
            rendered = Path(scratch) / mode
            render.render_animation(stage, rendered, small, frames, thumbnails=True)
            thumbnails = [render.frame_path(rendered, i, render.THUMBNAIL_SUFFIX) for i in frames]
            tiles += [read_png(path) for path in thumbnails]
            labels += [f"{mode} · {i}" for i in frames]
        write_contact_sheet(output, tiles, labels, columns=len(frames))
    return output
