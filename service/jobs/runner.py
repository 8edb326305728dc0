"""The job runner: takes queued jobs in priority order and fans their frames out to Dask.

A job's steps are each restart-safe. Its keyframes and USD are written whole (renamed into
place) and count only once :meth:`JobStore.prepare` has recorded its frames; each frame
counts once its artifacts are stored and recorded; previews are remade until the job is
marked succeeded. A crash at any point therefore resumes where the record says, and a stop
(:meth:`JobRunner.request_stop`) puts the running job back in the queue with its frames kept.
"""

from __future__ import annotations

import json
import logging
import shutil
import threading
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from distributed import Client, Future, wait

from ..motion import Animation, animation_document, animation_from_plan, turntable_animation
from ..render import write_previews
from ..usd import resolve_scene, write_animation
from .admission import Limits, admit_job_drag
from .artifacts import ArtifactStore
from .failpoints import failpoint
from .models import FrameStatus, JobCreate, JobStatus
from .retention import Retention
from .store import JobRow, JobStore, StoredFrame
from .tasks import CHUNK_STARTED, render_chunk

__all__ = ["JobRunner"]

log = logging.getLogger(__name__)

#: Seconds between retention passes.
RETENTION_EVERY_S = 60.0


class JobRunner:
    """One job at a time; its frames in chunks on the cluster, each chunk retried on failure.

    Parameters
    ----------
    store : JobStore
    artifacts : ArtifactStore
    jobs_dir : Path
        Per-job folders for the USD, the keyframes and the previews.
    client : distributed.Client
    limits : Limits
        The limits the job was admitted under; a drag is planned under them again.
    retention : Retention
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
        limits: Limits,
        retention: Retention,
        chunk_size: int = 4,
        retries: int = 2,
    ) -> None:
        self.store = store
        self.artifacts = artifacts
        self.jobs_dir = jobs_dir
        self.scratch_dir = artifacts.root.parent / "scratch"
        self.client = client
        self.limits = limits
        self.retention = retention
        self.chunk_size = chunk_size
        self.retries = retries
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="job-runner", daemon=True)

    def start(self) -> None:
        self.store.requeue_running()
        self._sweep_scratch()
        self.retention.tick()
        self.client.subscribe_topic(CHUNK_STARTED, self._chunk_started)
        self._thread.start()

    def _chunk_started(self, event: tuple[float, dict[str, Any]]) -> None:
        _, message = event
        self.store.frames_started(message["job"], message["frames"])

    def _sweep_scratch(self, older_than_s: float = 3600.0) -> None:
        """Remove what workers that died mid-chunk left in the scratch folder."""
        if not self.scratch_dir.is_dir():
            return
        cutoff = time.time() - older_than_s
        for folder in self.scratch_dir.iterdir():
            if folder.stat().st_mtime < cutoff:
                shutil.rmtree(folder, ignore_errors=True)

    def request_stop(self) -> None:
        """Stop soon: the running job's outstanding chunks are canceled and it is requeued."""
        self._stop.set()

    def stop(self, timeout: float = 30.0) -> None:
        """Stop and wait for the running job to be put back."""
        self._stop.set()
        self._thread.join(timeout=timeout)

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def worker_count(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def job_dir(self, job_id: str) -> Path:
        return self.jobs_dir / job_id

    def _loop(self) -> None:
        next_retention = time.monotonic() + RETENTION_EVERY_S
        while not self._stop.is_set():
            if time.monotonic() >= next_retention:
                self.retention.tick()
                next_retention = time.monotonic() + RETENTION_EVERY_S
            job = self.store.next_queued()
            if job is None:
                self._stop.wait(0.2)
                continue
            try:
                outcome = self._run(job)
            except Exception as exc:  # a job must end, whatever went wrong in it
                log.exception("job %s failed", job.id)
                outcome = JobStatus.failed, f"{exc.__class__.__name__}: {exc}"
            if outcome is None:
                self.store.interrupt(job.id)
                continue
            # Frames stored by a chunk that ran twice (its worker died after storing) and
            # that no record names; files may be coarser than the clock, hence the second.
            since = job.created_at.timestamp() - 1.0
            swept = self.artifacts.sweep(self.store.referenced_digests(), since)
            if swept:
                log.info("job %s: removed %d unreferenced frame file(s)", job.id, swept)
            self.store.finish(job.id, *outcome)

    def _animation(self, request: JobCreate) -> Animation:
        settings = request.animation
        if request.drag is not None:
            plan, _ = admit_job_drag(request, self.limits)
            return animation_from_plan(plan, fps=settings.fps, interpolation=settings.interpolation)
        assert request.turntable is not None
        spec = request.turntable
        return turntable_animation(
            frames=spec.frames, axis=spec.axis, degrees=spec.degrees, fps=settings.fps
        )

    def _prepare(self, job: JobRow, request: JobCreate) -> Path:
        """Keyframes and USD for the job, made once; recorded last, so a crash redoes them."""
        folder = self.job_dir(job.id)
        usd = folder / "animation.usda"
        if job.prepared:
            return usd
        self.store.set_activity(job.id, "computing keyframes and writing the USD")
        animation = self._animation(request)
        folder.mkdir(parents=True, exist_ok=True)
        partial = folder / ".keyframes.json.partial"
        partial.write_text(json.dumps(animation_document(animation)), encoding="utf-8")
        partial.replace(folder / "keyframes.json")
        failpoint("keyframes-written")
        write_animation(animation, resolve_scene(request.scene), usd, provenance={"job": job.id})
        failpoint("usd-written")
        self.store.prepare(job.id, len(animation.frame_times))
        return usd

    def _run(self, job: JobRow) -> tuple[JobStatus, str | None] | None:
        """Render the job's outstanding frames; how it ended, or None when stopped."""
        request = JobCreate.model_validate(self.store.request(job.id))
        usd = self._prepare(job, request)
        options = request.render.options()
        pending = [f.index for f in self.store.frames(job.id) if f.status != FrameStatus.done]
        chunks = [pending[i : i + self.chunk_size] for i in range(0, len(pending), self.chunk_size)]
        payload = {**asdict(options), "aovs": list(options.aovs)}
        futures: dict[Future, list[int]] = {
            self.client.submit(
                render_chunk,
                job.id,
                str(usd),
                chunk,
                payload,
                str(self.artifacts.root),
                str(self.scratch_dir),
                pure=False,
                retries=self.retries,
            ): chunk
            for chunk in chunks
        }
        self.store.set_activity(job.id, f"rendering {len(pending)} frames in {len(chunks)} chunks")
        waiting, failures = set(futures), []
        while waiting:
            if self._stop.is_set():
                self.client.cancel(list(waiting))
                return None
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
                    error = f"{exc.__class__.__name__}: {exc}"
                    failures.append(f"frames {futures[future]}: {error}")
                    self.store.frame_failed(job.id, futures[future], error)
                    continue
                for frame in results:
                    self.store.frame_done(
                        job.id,
                        StoredFrame(
                            frame["index"],
                            frame["exr"],
                            frame["png"],
                            frame["thumb"],
                            frame["sizes"],
                        ),
                    )
                    failpoint("frame-recorded")
        if failures:
            return (
                JobStatus.failed,
                f"{len(failures)} chunk(s) failed after {self.retries + 1} tries; first: {failures[0]}",
            )
        self.store.set_activity(job.id, "making the contact sheet and the GIF")
        self._previews(job.id, request.animation.fps)
        failpoint("previews-written")
        return JobStatus.succeeded, None

    def _previews(self, job_id: str, fps: float) -> None:
        """The contact sheet and animated GIF of a finished job, from its frames' thumbnails."""
        frames = self.store.frames(job_id)
        thumbs = [f.thumb for f in frames]
        if not frames or None in thumbs:
            return
        paths = [self.artifacts.path(t) for t in thumbs if t is not None]
        write_previews(self.job_dir(job_id), paths, [str(f.index) for f in frames], fps)
