"""What runs on a Dask worker: render a chunk of frames straight into the artifact store."""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

from pxr import Sdf, Usd

from ..render import FrameRenderer, RenderOptions, frame_path, render_animation
from .artifacts import ArtifactStore

__all__ = ["render_chunk"]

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
    usd_path: str,
    indices: list[int],
    options: dict[str, Any],
    artifacts_root: str,
    scratch_root: str,
) -> list[dict[str, Any]]:
    """Render frames ``indices`` of a job's USD; store each EXR and PNG; return their digests.

    Frames are written under ``scratch_root`` (on the store's file system), then renamed into
    the store. Frames are deterministic, so a chunk run twice stores nothing twice.

    Returns
    -------
    list of dict
        ``{"index", "exr", "png", "seconds"}`` per frame: hashes only, the bytes are in the store.
    """
    render_options = RenderOptions(**{**options, "aovs": tuple(options["aovs"])})
    stage, renderer = _renderer(usd_path, render_options)
    store = ArtifactStore(Path(artifacts_root))
    Path(scratch_root).mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix="chunk-", dir=scratch_root))
    try:
        result = render_animation(stage, scratch, render_options, indices, renderer=renderer)
        return [
            {
                "index": frame.index,
                "exr": store.put(frame.path),
                "png": store.put(frame_path(scratch, frame.index, ".png"))
                if render_options.png
                else None,
                "seconds": frame.render_seconds,
            }
            for frame in result.frames
        ]
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
