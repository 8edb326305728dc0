"""What runs on a Dask worker: fetch a job's inputs, render a chunk, store the frames.

A worker needs the package, the scheduler's address and the store's credentials; nothing
of the server's disk. Inputs come from the store through a per-worker cache, frames go back
to it by content.
"""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
import threading
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from distributed import get_worker
from distributed.utils import sync
from pxr import Sdf, Usd

from .. import render
from ..analysis.compare import COMPARISON_SHEET, render_comparison
from ..render.options import RenderOptions
from ..storage import InputCache, Store, StoreSpec
from ..storage.artifacts import file_digest
from .artifacts import JobArtifacts, JobInputs

if TYPE_CHECKING:
    from ..render import FrameRenderer

__all__ = [
    "CACHE_BYTES_ENV",
    "CHUNK_STARTED",
    "FRAMES_STORING",
    "load_renderer",
    "render_chunk",
    "render_comparison_chunk",
]

#: The Dask event topic on which a worker says it has begun a chunk: ``{"job", "frames"}``.
#: The runner counts attempts from these, so a retry on another worker counts too.
CHUNK_STARTED = "arcball-chunk-started"

#: Sent before a chunk stores its files, ``{"job", "digests"}``, and acknowledged by the
#: scheduler: if the worker dies before its result arrives, the runner still knows what it
#: may have left in the store.
FRAMES_STORING = "arcball-frames-storing"

#: Bytes of job inputs a worker keeps between chunks (default 2 GiB).
CACHE_BYTES_ENV = "ARCBALL_WORKER_CACHE_BYTES"

# A worker process keeps the scene it translated last, for the next chunk of the same job.
# Only one: a scene left alive slows every other scene's frames, as each call through a
# Mitsuba pointer (shape, BSDF, emitter) traces every instance the process holds, whichever
# scene it belongs to. 24 frames of 16² took 0.7 s with one scene alive, 1.5 s with two and
# 3.6 s with three; translating a small scene again takes about 30 ms. At most one entry.
_RENDERERS: dict[tuple[str, tuple[Any, ...]], tuple[Usd.Stage, FrameRenderer]] = {}


_loading = threading.Lock()


def load_renderer() -> None:
    """Import the renderer (Mitsuba, Dr.Jit) and set its variant, one thread at a time.

    Their first imports are not safe in two threads at once, and a worker's warm-up runs
    beside its first chunk: a thread can be left with a module half made ("module 'mitsuba'
    has no attribute 'register_integrator'", as Mitsuba replaces its own package in
    ``sys.modules`` while it loads). Every task comes through here before it renders.
    """
    with _loading:
        from ..render import frames  # noqa: F401

        render.select_variant()


@functools.cache
def _store(spec: StoreSpec) -> Store:
    return spec.open()


def _cache() -> InputCache:
    root = Path(get_worker().local_directory) / "arcball-inputs"
    root.mkdir(exist_ok=True)
    return InputCache(root, int(os.environ.get(CACHE_BYTES_ENV, 2 << 30)))


def _renderer(usd_path: str, options: RenderOptions) -> tuple[Usd.Stage, FrameRenderer]:
    key = (usd_path, tuple(asdict(options).items()))
    if key not in _RENDERERS:
        _RENDERERS.clear()  # before the next is built, so that the two are never alive at once
        layer = Sdf.Layer.FindOrOpen(usd_path)
        stage = Usd.Stage.Open(layer)
        _RENDERERS[key] = (stage, render.FrameRenderer(stage, options))
    return _RENDERERS[key]


def _render_options(options: dict[str, Any]) -> RenderOptions:
    return RenderOptions(**{**options, "aovs": tuple(options["aovs"])})


def render_chunk(
    job_id: str,
    inputs: JobInputs,
    indices: list[int],
    options: dict[str, Any],
    spec: StoreSpec,
    draft: bool = False,
) -> dict[str, Any]:
    """Render frames ``indices`` of a job; store each EXR, PNG and thumbnail by content.

    Frames are deterministic up to the last bits of a pixel, so a chunk run twice stores
    nothing twice, or a copy the runner removes. A ``draft`` chunk (a progressive job's first
    look) says so when it starts, and its frames count no attempt.

    Returns
    -------
    dict
        ``"frames"``: ``{"index", "exr", "png", "thumb", "sizes", "seconds"}`` per frame
        (digests and their sizes in bytes; the bytes themselves are in the store);
        ``"report"``: what the renderer could not translate, a line each.
    """
    worker = get_worker()
    worker.log_event(CHUNK_STARTED, {"job": job_id, "frames": indices, "draft": draft})
    load_renderer()
    store = _store(spec)
    folder = _cache().fetch(store, inputs.keys, inputs.digests)
    render_options = _render_options(options)
    stage, renderer = _renderer(str(folder / "animation.usda"), render_options)
    scratch = Path(tempfile.mkdtemp(prefix="chunk-", dir=worker.local_directory))
    try:
        result = render.render_animation(
            stage, scratch, render_options, indices, thumbnails=True, renderer=renderer
        )
        frames, files = [], {}
        for frame in result.frames:
            paths = {
                "exr": frame.path,
                "thumb": render.frame_path(scratch, frame.index, render.THUMBNAIL_SUFFIX),
            }
            if render_options.png:
                paths["png"] = render.frame_path(scratch, frame.index, ".png")
            digests = {name: file_digest(path) for name, path in paths.items()}
            files.update({digests[name]: path for name, path in paths.items()})
            frames.append(
                {
                    "index": frame.index,
                    **{name: digests.get(name) for name in ("exr", "png", "thumb")},
                    "sizes": {digests[n]: path.stat().st_size for n, path in paths.items()},
                    "seconds": frame.render_seconds,
                    "spp": frame.spp,
                    "noise": frame.noise,
                }
            )
        # Said to the scheduler, and answered, before any file exists: a worker's own event
        # queue may still hold the message when it is killed after storing.
        announcement = {"job": job_id, "digests": sorted(files)}
        sync(worker.loop, worker.scheduler.log_event, topic=FRAMES_STORING, msg=announcement)
        content = JobArtifacts(store).frames
        for digest, path in files.items():
            content.put(path, digest)
        return {"frames": frames, "report": list(result.report)}
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def render_comparison_chunk(
    spec: StoreSpec, job_id: str, inputs: JobInputs, options: dict[str, Any], indices: list[int]
) -> dict[str, Any]:
    """Render frames ``indices`` of a drag job under every mapping (its ``compare-MODE.usda``)
    and store the sheet as its ``compare-modes.png``.

    Returns
    -------
    dict
        No frames, and no report (the job's own chunks give it).
    """
    worker = get_worker()
    load_renderer()
    store = _store(spec)
    folder = _cache().fetch(store, inputs.keys, inputs.digests)
    scratch = Path(tempfile.mkdtemp(prefix="compare-", dir=worker.local_directory))
    try:
        sheet = render_comparison(folder, indices, _render_options(options), scratch / "sheet.png")
        store.put_file(sheet, JobArtifacts(store).key(job_id, COMPARISON_SHEET))
        return {"frames": [], "report": []}
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
