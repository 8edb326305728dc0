"""What runs on a Dask worker: render a chunk of frames straight into the artifact store."""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

from distributed import get_worker
from pxr import Sdf, Usd

from ..render import THUMBNAIL_SUFFIX, FrameRenderer, RenderOptions, frame_path, render_animation
from .artifacts import ArtifactStore

__all__ = ["CHUNK_STARTED", "render_chunk"]

#: The Dask event topic on which a worker says it has begun a chunk: ``{"job", "frames"}``.
#: The runner counts attempts from these, so a retry on another worker counts too.
CHUNK_STARTED = "arcball-chunk-started"

# A worker process keeps its translated scenes between chunks of the same job.
_RENDERERS: dict[tuple[str, tuple[Any, ...]], tuple[Usd.Stage, FrameRenderer]] = {}
_KEEP = 2


def _renderer(usd_path: str, options: RenderOptions) -> tuple[Usd.Stage, FrameRenderer]:
    key = (usd_path, tuple(asdict(options).items()))
    if key not in _RENDERERS:
        while len(_RENDERERS) >= _KEEP:
            _RENDERERS.pop(next(iter(_RENDERERS)))
        layer = Sdf.Layer.FindOrOpen(usd_path)
        stage = Usd.Stage.Open(layer)
        _RENDERERS[key] = (stage, FrameRenderer(stage, options))
    return _RENDERERS[key]


def render_chunk(
    job_id: str,
    usd_path: str,
    indices: list[int],
    options: dict[str, Any],
    artifacts_root: str,
    scratch_root: str,
) -> list[dict[str, Any]]:
    """Render frames ``indices`` of a job's USD; store each EXR, PNG and thumbnail.

    Frames are written under ``scratch_root`` (on the store's file system), then renamed into
    the store. Frames are deterministic, so a chunk run twice stores nothing twice.

    Returns
    -------
    list of dict
        ``{"index", "exr", "png", "thumb", "sizes", "seconds"}`` per frame: digests and their
        sizes in bytes; the bytes themselves are in the store.
    """
    get_worker().log_event(CHUNK_STARTED, {"job": job_id, "frames": indices})
    render_options = RenderOptions(**{**options, "aovs": tuple(options["aovs"])})
    stage, renderer = _renderer(usd_path, render_options)
    store = ArtifactStore(Path(artifacts_root))
    Path(scratch_root).mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix="chunk-", dir=scratch_root))
    try:
        result = render_animation(
            stage, scratch, render_options, indices, thumbnails=True, renderer=renderer
        )
        frames = []
        for frame in result.frames:
            files = {"exr": frame.path, "thumb": frame_path(scratch, frame.index, THUMBNAIL_SUFFIX)}
            if render_options.png:
                files["png"] = frame_path(scratch, frame.index, ".png")
            sizes = {name: path.stat().st_size for name, path in files.items()}
            digests = {name: store.put(path) for name, path in files.items()}
            frames.append(
                {
                    "index": frame.index,
                    **{name: digests.get(name) for name in ("exr", "png", "thumb")},
                    "sizes": {digests[name]: size for name, size in sizes.items()},
                    "seconds": frame.render_seconds,
                }
            )
        return frames
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
