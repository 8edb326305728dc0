"""The job runner: takes queued jobs in priority order and fans their frames out to Dask."""

from __future__ import annotations

import json
import logging
import shutil
import threading
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from distributed import Client, Future, wait

from ..motion import animation_document, animation_from_drag, parse_drag_path, turntable_animation
from ..render.output import write_contact_sheet, write_gif
from ..usd import resolve_scene, write_animation
from .artifacts import ArtifactStore
from .models import JobCreate, JobStatus
from .store import JobRow, JobStore
from .tasks import render_chunk

__all__ = ["JobRunner"]

log = logging.getLogger(__name__)


class JobRunner:
    """One job at a time; its frames in chunks on the cluster, each chunk retried on failure.

    Parameters
    ----------
    store : JobStore
    artifacts : ArtifactStore
    jobs_dir : Path
        Per-job folders for the USD, the keyframes and the previews.
    client : distributed.Client
    chunk_size : int
        Frames per Dask task.
    retries : int
        How often a chunk is tried again (on a worker that died, on an error) before its
        frames count as failed.
    """

    def __init__(
        self,
        store: JobStore,
        artifacts: ArtifactStore,
        jobs_dir: Path,
        client: Client,
        chunk_size: int = 4,
        retries: int = 2,
    ) -> None:
        self.store = store
        self.artifacts = artifacts
        self.jobs_dir = jobs_dir
        self.scratch_dir = artifacts.root.parent / "scratch"
        self.client = client
        self.chunk_size = chunk_size
        self.retries = retries
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="job-runner", daemon=True)

    def start(self) -> None:
        self.store.requeue_running()
        self._sweep_scratch()
        self._thread.start()

    def _sweep_scratch(self, older_than_s: float = 3600.0) -> None:
        """Remove what workers that died mid-chunk left in the scratch folder."""
        if not self.scratch_dir.is_dir():
            return
        cutoff = time.time() - older_than_s
        for folder in self.scratch_dir.iterdir():
            if folder.stat().st_mtime < cutoff:
                shutil.rmtree(folder, ignore_errors=True)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def worker_count(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def job_dir(self, job_id: str) -> Path:
        return self.jobs_dir / job_id

    def _loop(self) -> None:
        while not self._stop.is_set():
            job = self.store.next_queued()
            if job is None:
                self._stop.wait(0.2)
                continue
            started = time.time() - 1.0  # file times may be coarser than the clock
            try:
                status, error = self._run(job)
            except Exception as exc:  # a job must end, whatever went wrong in it
                log.exception("job %s failed", job.id)
                status, error = JobStatus.failed, f"{exc.__class__.__name__}: {exc}"
            swept = self.artifacts.sweep(self.store.referenced_digests(), started)
            if swept:
                log.info("job %s: removed %d unreferenced frame file(s)", job.id, swept)
            self.store.finish(job.id, status, error)

    def _prepare(self, job: JobRow) -> Path:
        """Keyframes and USD for the job, made once (kept across restarts)."""
        folder = self.job_dir(job.id)
        usd = folder / "animation.usda"
        if usd.is_file():
            return usd
        request = JobCreate.model_validate(job.request)
        self.store.set_activity(job.id, "computing keyframes and writing the USD")
        settings = request.animation
        if request.drag is not None:
            animation = animation_from_drag(
                parse_drag_path(request.drag),
                fps=settings.fps,
                tolerance_deg=settings.tolerance_deg,
                interpolation=settings.interpolation,
            )
        else:
            assert request.turntable is not None
            spec = request.turntable
            animation = turntable_animation(
                frames=spec.frames, axis=spec.axis, degrees=spec.degrees, fps=settings.fps
            )
        folder.mkdir(parents=True, exist_ok=True)
        partial = folder / ".keyframes.json.partial"
        partial.write_text(json.dumps(animation_document(animation)), encoding="utf-8")
        partial.replace(folder / "keyframes.json")
        write_animation(animation, resolve_scene(request.scene), usd, provenance={"job": job.id})
        self.store.set_frames(job.id, len(animation.frame_times))
        return usd

    def _run(self, job: JobRow) -> tuple[JobStatus, str | None]:
        """Render the job's outstanding frames; return how it ended."""
        usd = self._prepare(job)
        options = JobCreate.model_validate(job.request).render.options()
        pending = [f.index for f in self.store.frames(job.id) if f.status != "done"]
        chunks = [pending[i : i + self.chunk_size] for i in range(0, len(pending), self.chunk_size)]
        payload = {**asdict(options), "aovs": list(options.aovs)}
        futures: dict[Future, list[int]] = {}
        for chunk in chunks:
            future = self.client.submit(
                render_chunk,
                str(usd),
                chunk,
                payload,
                str(self.artifacts.root),
                str(self.scratch_dir),
                pure=False,
                retries=self.retries,
            )
            futures[future] = chunk
            self.store.frame_started(job.id, chunk)
        self.store.set_activity(job.id, f"rendering {len(pending)} frames in {len(chunks)} chunks")
        waiting, failures = set(futures), []
        while waiting:
            current = self.store.get(job.id)
            if current is not None and current.cancel_requested:
                self.client.cancel(list(waiting))
                return JobStatus.canceled, None
            try:
                done, not_done = wait(list(waiting), timeout=0.5, return_when="FIRST_COMPLETED")
            except TimeoutError:
                continue
            waiting = set(not_done)
            for future in done:
                try:
                    results = future.result()
                except Exception as exc:
                    failures.append(f"frames {futures[future]}: {exc.__class__.__name__}: {exc}")
                    self.store.frame_failed(
                        job.id, futures[future], f"{exc.__class__.__name__}: {exc}"
                    )
                    continue
                for frame in results:
                    self.store.frame_done(job.id, frame["index"], frame["exr"], frame["png"])
        if failures:
            return (
                JobStatus.failed,
                f"{len(failures)} chunk(s) failed after {self.retries + 1} tries; first: {failures[0]}",
            )
        self._previews(job.id, JobCreate.model_validate(job.request).animation.fps)
        return JobStatus.succeeded, None

    def _previews(self, job_id: str, fps: float) -> None:
        """The contact sheet and animated GIF of a finished job, from its PNG frames."""
        frames = self.store.frames(job_id)
        images = []
        for frame in frames:
            if frame.png is None:
                return
            image = oiio.ImageBuf(str(self.artifacts.path(frame.png)))
            images.append(np.asarray(image.get_pixels(oiio.UINT8)))
        folder = self.job_dir(job_id)
        write_contact_sheet(folder / "contact-sheet.png", images, [str(f.index) for f in frames])
        write_gif(folder / "preview.gif", images, fps)
