"""The frame loop: a stage rendered frame by frame (:class:`~.renderer.FrameRenderer`), each
frame's files written on a background thread while the next one renders."""

from __future__ import annotations

import contextlib
import json
import tempfile
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Usd

from ..rotation import quaternion_from_matrix
from ..rotation.quaternion import Array
from ..usd import read_animation
from .layers import denoised_rgb, exr_pixels
from .options import RenderOptions
from .output import (
    read_png,
    srgb_preview,
    thumbnail,
    write_exr,
    write_png,
    write_previews,
)
from .renderer import FrameRenderer
from .variant import DEFAULT_VARIANT

__all__ = [
    "THUMBNAIL_SUFFIX",
    "FrameResult",
    "RenderResult",
    "frame_count",
    "frame_path",
    "render_animation",
]

Progress = Callable[[int, int], None]


def frame_count(stage: Usd.Stage) -> int:
    """Frames of a stage: one per whole time code from its start to its end."""
    return round(stage.GetEndTimeCode() - stage.GetStartTimeCode()) + 1


def frame_path(folder: Path, index: int, suffix: str = ".exr") -> Path:
    """``folder/frame.0007.exr``: zero-padded so that names sort as frames do."""
    return folder / f"frame.{index:04d}{suffix}"


#: The suffix of a frame's thumbnail, the small sRGB image previews are made of.
THUMBNAIL_SUFFIX = ".thumb.png"


@dataclass(frozen=True)
class FrameResult:
    """One written frame."""

    index: int
    time: float
    path: Path
    orientation: tuple[float, float, float, float]
    render_seconds: float
    spp: int
    noise: float | None = None


@dataclass(frozen=True)
class RenderResult:
    """What a render wrote, how, and what it could not translate."""

    frames: list[FrameResult]
    variant: str
    report: list[str]
    previews: list[Path] = field(default_factory=list)


def _authored_at(stage: Usd.Stage) -> str:
    path = Path(stage.GetRootLayer().realPath or "")
    stamp = path.stat().st_mtime if path.is_file() else 0.0
    return datetime.fromtimestamp(stamp, UTC).strftime("%Y:%m:%d %H:%M:%S")


def _orientation(
    transforms: dict[str, Array], still: set[str | None]
) -> tuple[float, float, float, float]:
    """The turning object's orientation: ``/World/Object``'s, or the first moving prim's
    that is not ``still`` (the camera, the lights: identity when only they move)."""
    others = (m for path, m in transforms.items() if path not in still)
    matrix = transforms.get("/World/Object", next(others, np.eye(4)))
    w, x, y, z = quaternion_from_matrix(matrix[:3, :3]).tolist()
    return w, x, y, z


class _Writer:
    """Writes a frame's files on a background thread while the next frame renders.

    :meth:`caught_up` waits for all but the last frame's writes, so a slow disk cannot let
    rendered frames pile up in memory.
    """

    def __init__(self) -> None:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="frame-writer")
        self._frame: list[Future[None]] = []
        self._earlier: list[Future[None]] = []

    def __enter__(self) -> _Writer:
        return self

    def __exit__(self, *exc: object) -> None:
        self._pool.shutdown(wait=True)

    def submit(self, write: Callable[..., None], *args: Any, **kwargs: Any) -> None:
        self._frame.append(self._pool.submit(write, *args, **kwargs))

    def caught_up(self) -> None:
        for future in self._earlier:
            future.result()
        self._earlier, self._frame = self._frame, []

    def close(self) -> None:
        """Wait for every write; raise the first error."""
        for future in self._earlier + self._frame:
            future.result()
        self._earlier, self._frame = [], []


def render_animation(
    stage: Usd.Stage,
    folder: Path,
    options: RenderOptions,
    frames: Sequence[int] | None = None,
    *,
    preview: bool = False,
    thumbnails: bool = False,
    progress: Progress | None = None,
    variant: str = DEFAULT_VARIANT,
    renderer: FrameRenderer | None = None,
) -> RenderResult:
    """Render frames of a stage into ``folder`` as EXR (and PNG, contact sheet, GIF).

    Parameters
    ----------
    stage : Usd.Stage
    folder : Path
    options : RenderOptions
    frames : sequence of int, optional
        Frame indices from 0 (time code ``start + i``); all frames by default.
    preview : bool
        Also write ``contact-sheet.png``, ``preview.gif`` and ``preview.mp4`` (from files on
        disk, so memory does not grow with the frames: the MP4 from the PNGs when
        ``options.png``, else from the thumbnails).
    thumbnails : bool
        Keep each frame's thumbnail as ``frame.0007.thumb.png``.
    progress : callable, optional
        Called as ``progress(done, total)`` after each frame is rendered.
    renderer : FrameRenderer, optional
        One already translated for this stage and options, to reuse between calls.
    """
    start = stage.GetStartTimeCode()
    indices = list(range(frame_count(stage))) if frames is None else list(frames)
    folder.mkdir(parents=True, exist_ok=True)
    renderer = renderer or FrameRenderer(stage, options, variant)
    animation = read_animation(stage, [start + i for i in indices])
    camera = renderer.translation.camera
    still = {camera.prim_path, *renderer.translation.moving_lights.values()}
    static_metadata: dict[str, Any] = {
        "arcball:renderer": f"Mitsuba {renderer.mi.__version__}",
        "arcball:variant": renderer.variant,
        "arcball:integrator": options.integrator,
        "arcball:sampler": options.sampler,
        "arcball:pixel_filter": options.reconstruction_filter,
        # The animation's time, not the render's: the same frame gives the same bytes, so a
        # frame rendered twice (a worker lost mid-chunk) is stored once by its hash.
        "DateTime": _authored_at(stage),
        **({"arcball:noise_target": options.noise} if options.noise is not None else {}),
        # The id channel's meshes, by id.
        **(
            {"arcball:instances": json.dumps(renderer.ids.instances)}
            if "instance" in options.aovs
            else {}
        ),
    }
    results: list[FrameResult] = []
    with contextlib.ExitStack() as stack:
        # Thumbnails the previews are made of: kept beside the frames, or only until then.
        thumbs = (
            folder
            if thumbnails or not preview
            else Path(
                stack.enter_context(tempfile.TemporaryDirectory(prefix=".thumbs-", dir=folder))
            )
        )
        writer = stack.enter_context(_Writer())
        for n, index in enumerate(indices):
            transforms = {path: m[n] for path, m in animation.transforms.items()}
            began = time.perf_counter()
            renderer.move(transforms, start + index)
            rendered = renderer.render_frame(index)
            pixels = rendered.pixels
            if options.denoise:
                pixels[..., :3] = denoised_rgb(pixels, options)
            seconds = time.perf_counter() - began
            orientation = _orientation(transforms, still)
            metadata = {
                **static_metadata,
                # OpenEXR's standard attribute, in Imath's row-vector convention.
                "worldToCamera": np.linalg.inv(renderer.camera_to_world).T,
                "arcball:fov_x_deg": renderer.lens.fov_x_deg,
                # The principal point's offset from the centre (fractions of width, height).
                "arcball:principal_offset": " ".join(f"{c:.9g}" for c in renderer.lens.offset),
                "arcball:frame": index,
                "arcball:time": float(index / renderer.fps),
                "arcball:orientation": " ".join(f"{c:.9g}" for c in orientation),
                # The model's whole placement (rows of its column-vector matrix): the
                # rigid motion between two frames, for their optical flow.
                "arcball:object_to_world": " ".join(
                    f"{c:.9g}" for c in renderer.ids.object_to_world.ravel()
                ),
                "arcball:spp": rendered.spp,
                **({"arcball:noise": rendered.noise} if rendered.noise is not None else {}),
            }
            path = frame_path(folder, index)
            surfaces = renderer.surfaces() if options.surface_aovs else None
            exr = exr_pixels(pixels, options, surfaces, renderer.camera_to_world)
            writer.submit(
                write_exr,
                path,
                exr,
                options.channel_names(),
                metadata,
                float32=options.float32,
                float32_channels=options.float32_channels(),
            )
            if options.png or preview or thumbnails:
                image = srgb_preview(pixels[..., :4])
                if options.png:
                    writer.submit(write_png, frame_path(folder, index, ".png"), image)
                if preview or thumbnails:
                    small = thumbnail(image)
                    writer.submit(write_png, frame_path(thumbs, index, THUMBNAIL_SUFFIX), small)
            writer.caught_up()
            results.append(
                FrameResult(
                    index,
                    index / renderer.fps,
                    path,
                    orientation,
                    seconds,
                    rendered.spp,
                    rendered.noise,
                )
            )
            if progress is not None:
                progress(n + 1, len(indices))
        writer.close()
        written_previews: list[Path] = []
        if preview and indices:
            # The MP4 at the frames' own size where their PNGs were written.
            video = (read_png(frame_path(folder, i, ".png")) for i in indices)
            written_previews = write_previews(
                folder,
                [frame_path(thumbs, i, THUMBNAIL_SUFFIX) for i in indices],
                [f"{i}" for i in indices],
                renderer.fps,
                video if options.png else None,
            )
    return RenderResult(results, renderer.variant, renderer.translation.report, written_previews)
