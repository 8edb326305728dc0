"""The job runner: several jobs at once, their frames shared out over one Dask cluster.

Scheduling. Up to ``limits.max_running`` jobs run together. The runner keeps about two chunks
per worker thread in flight and picks each next chunk from the running job of highest
priority; among equals, from the one with the fewest chunks in flight, so a small job is not
starved behind a long one. Chunks not yet submitted take a changed priority. Submitted chunks
carry their job's priority to Dask, which orders what waits on the scheduler the same way.

Restart safety. A job's keyframes and USD are published to the store whole and count only once
:meth:`JobStore.prepare` has recorded its frames; each frame counts once its artifacts are
stored and recorded; previews are remade until the job is marked succeeded. A crash at any
point resumes where the record says, and a stop (:meth:`JobRunner.request_stop`) puts the
running jobs back in the queue with their frames kept.
The node that leads (:mod:`.leader`) calls the runner's turns.
"""

from __future__ import annotations

import functools
import logging
import shutil
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from distributed import Client, Future, wait
from distributed.client import CancelledError
from distributed.comm.core import CommClosedError
from prometheus_client import CollectorRegistry

from ..analysis.compare import COMPARISON_SHEET, comparison_frames
from ..database import DatabaseUnavailableError
from ..render.presets import draft_options
from ..storage import StoreSpec
from ..usd import resolve_scene
from .admission import Limits
from .artifacts import JobArtifacts
from .assets import AssetLibrary, asset_id_of
from .chunks import IN_FLIGHT_PER_SLOT
from .failpoints import failpoint
from .late import LateFiles, remove_unnamed, sweep_unrecorded
from .models import FrameStatus, JobCreate, JobStatus
from .retention import Retention
from .running import Chunk, RunningJob, plan_chunks, stored_frame, task_options
from .steps import staging, store_dataset, store_previews, write_motion
from .store import JobRow, JobStore
from .tasks import CHUNK_STARTED, FRAMES_STORING, render_chunk, render_comparison_chunk
from .telemetry import RunnerMetrics

__all__ = ["JobRunner"]

log = logging.getLogger(__name__)

#: Seconds between retention passes.
RETENTION_EVERY_S = 60.0


class JobRunner:
    """Runs the queue on the cluster; each chunk retried on failure.

    Parameters
    ----------
    store : JobStore
    artifacts : JobArtifacts
        Where inputs, frames and previews go; workers open the same store from its spec.
    staging_dir : Path
        A local folder where a job's USD and previews are made before they are published.
    client : distributed.Client
    limits : Limits
        The limits jobs were admitted under (a drag is planned under them again), and
        ``max_running``.
    retention : Retention
    retries : int
        How often a chunk is tried again (on a worker that died, on an error) before its
        frames count as failed.
    on_end : callable, optional
        Told of each job that ends, ``(job, request, status, error)``; it must return at once.
    metrics : RunnerMetrics, optional
        Where frames, their seconds and chunk retries are counted (``/metrics``).
    """

    def __init__(
        self,
        store: JobStore,
        artifacts: JobArtifacts,
        staging_dir: Path,
        client: Client,
        limits: Limits,
        retention: Retention,
        assets: AssetLibrary,
        retries: int = 2,
        on_end: Callable[[JobRow, JobCreate, JobStatus, str | None], None] | None = None,
        metrics: RunnerMetrics | None = None,
    ) -> None:
        self.store = store
        self.artifacts = artifacts
        self.spec: StoreSpec = artifacts.store.spec
        self.staging_dir = staging_dir
        self.client = client
        self.limits = limits
        self.retention = retention
        self.assets = assets
        self.retries = retries
        self.on_end = on_end
        self.metrics = metrics or RunnerMetrics(CollectorRegistry())
        self._running: dict[str, RunningJob] = {}
        self._late = LateFiles()
        self._stop = threading.Event()
        self._wakeup = threading.Event()
        self._slots = (0.0, 1)
        self._next_retention = 0.0

    def subscribe(self) -> None:
        """Hear from the workers of chunks starting and of files being stored."""
        self.client.subscribe_topic(CHUNK_STARTED, self._chunk_started)
        self.client.subscribe_topic(FRAMES_STORING, self._frames_storing)

    def begin_term(self) -> None:
        """Begin running the queue (at start, or on taking the lead): jobs left running go
        back to the queue, and frames no record names go."""
        self.store.requeue_running()
        shutil.rmtree(self.staging_dir, ignore_errors=True)
        sweep_unrecorded(self.store, self.artifacts.frames)
        self.retention.tick()
        self._next_retention = time.monotonic() + RETENTION_EVERY_S

    def _chunk_started(self, event: tuple[float, dict[str, Any]]) -> None:
        _, message = event
        running = self._running.get(message["job"])
        if running is not None and not running.first_start(message["frames"], message.get("draft")):
            self.metrics.chunk_retries.inc()
        if not message.get("draft"):  # a frame's attempts count its final renders
            self.store.frames_started(message["job"], message["frames"])

    def _frames_storing(self, event: tuple[float, dict[str, Any]]) -> None:
        _, message = event
        running = self._running.get(message["job"])
        if running is not None:
            running.stored.update(message["digests"])
            return
        self._late.add(message["job"], message["digests"])

    def request_stop(self) -> None:
        """Stop soon: running jobs' outstanding chunks are canceled and they are requeued."""
        self._stop.set()
        self._wakeup.set()

    def wake(self) -> None:
        """Take a job queued through this process now, not at the next turn (up to 0.2 s on)."""
        self._wakeup.set()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def wait(self, seconds: float) -> None:
        """Sleep, waking at once when asked to stop."""
        self._stop.wait(seconds)

    def worker_count(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def slots(self) -> int:
        """Worker threads in the cluster (asked of the scheduler at most once a second)."""
        asked, slots = self._slots
        if time.monotonic() - asked > 1.0:
            slots = sum(self.client.nthreads().values())
            self._slots = (time.monotonic(), slots)
        return slots

    # The loop

    def step(self) -> None:
        """One turn: take queued jobs, follow requests, submit chunks, record results."""
        if time.monotonic() >= self._next_retention:
            self.retention.tick()
            self._next_retention = time.monotonic() + RETENTION_EVERY_S
        self._take_queued()
        stored = {d for r in list(self._running.values()) for d in r.stored}
        self._late.sweep(self.store, self.artifacts.frames, stored)
        self._follow_requests()
        self._submit()
        self._collect()
        for running in [r for r in self._running.values() if not r.outstanding]:
            self._guard(running, functools.partial(self._complete, running))

    def put_back(self) -> None:
        """Stopping: the running jobs' chunks are canceled and the jobs requeued."""
        for running in self._running.values():
            self.client.cancel(list(running.submitted))
            self.store.interrupt(running.job.id)
        self._running.clear()

    def abandon(self) -> None:
        """Not leading: cancel the chunks and write nothing (the next leader requeues)."""
        for running in self._running.values():
            self.client.cancel(list(running.submitted))
        self._running.clear()

    def _guard(self, running: RunningJob, step: Callable[[], None]) -> None:
        """Run one step of a job; whatever goes wrong in it ends that job, not the others
        (but a database that does not answer ends the leader's turn, not the job)."""
        try:
            step()
        except (DatabaseUnavailableError, CommClosedError):  # the turn's loss, not the job's
            raise
        except Exception as exc:
            log.exception("job %s failed", running.job.id, extra={"job_id": running.job.id})
            self._end(running, JobStatus.failed, f"{exc.__class__.__name__}: {exc}")

    def _take_queued(self) -> None:
        while len(self._running) < self.limits.max_running and not self._stop.is_set():
            job = self.store.next_queued(self.limits.max_running_per_owner)
            if job is None:
                return
            request = JobCreate.model_validate(self.store.request(job.id))
            try:
                self._running[job.id] = self._start(job, request)
            except (DatabaseUnavailableError, CommClosedError):
                raise
            except Exception as exc:
                log.exception("job %s failed", job.id, extra={"job_id": job.id})
                self._finish(job, request, JobStatus.failed, f"{exc.__class__.__name__}: {exc}")

    def _follow_requests(self) -> None:
        """Cancel requests and priority changes made since the last look."""
        for running in list(self._running.values()):
            current = self.store.get(running.job.id)
            if current is None:
                continue
            running.job = current
            if current.cancel_requested:
                self._end(running, JobStatus.canceled, None)

    def _submit(self) -> None:
        """Top the cluster up to its share of chunks in flight, best-ranked job first."""
        limit = max(self.slots(), 1) * IN_FLIGHT_PER_SLOT
        in_flight = sum(len(r.submitted) for r in self._running.values())
        while in_flight < limit:
            ready = [r for r in self._running.values() if r.drafts or r.waiting]
            if not ready:
                return
            running = min(ready, key=lambda r: r.rank)
            chunk, options = running.next_chunk()
            job_id, inputs = running.job.id, running.inputs
            task, arguments = (
                (render_comparison_chunk, (self.spec, job_id, inputs, options, chunk.frames))
                if chunk.comparison
                else (render_chunk, (job_id, inputs, chunk.frames, options, self.spec, chunk.draft))
            )
            future = self.client.submit(
                task,
                *arguments,
                pure=False,
                retries=self.retries,
                priority=running.job.priority,
            )
            running.submitted[future] = chunk
            in_flight += 1

    def _collect(self) -> None:
        """Wait a moment for chunks to finish and record what they stored."""
        owners = {f: r for r in self._running.values() for f in r.submitted}
        if not owners:
            # Cleared before the next turn reads the queue, so no job queued since is missed.
            self._wakeup.wait(0.2)
            self._wakeup.clear()
            return
        try:
            done, _ = wait(list(owners), timeout=0.2, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return
        except CancelledError:  # some were lost with the scheduler: they are done too
            done = {f for f in owners if f.done()}
        for future in done:
            running = owners[future]
            if running.job.id in self._running:
                self._guard(running, functools.partial(self._record, running, future))

    def _record(self, running: RunningJob, future: Future) -> None:
        chunk = running.submitted.pop(future)
        try:
            results = future.result()
        except (CancelledError, CommClosedError):
            # Lost with a scheduler that went away (as it is being read, too), or a worker cut
            # off from it: rendered again, not counted against the chunk's tries.
            (running.drafts if chunk.draft else running.waiting).appendleft(chunk)
            self.metrics.chunk_retries.inc()
            return
        except Exception as exc:
            error = f"{exc.__class__.__name__}: {exc}"
            if chunk.comparison:
                running.failures.append(f"compare_modes: {error}")
                return
            if chunk.draft:  # the finals are still to come, and say what failed if they do
                warning = {"drafts": chunk.frames, "error": error}
                return self.store.log_event(running.job.id, "warning", warning)
            running.failures.append(f"frames {chunk.frames}: {error}")
            self.store.frame_failed(running.job.id, chunk.frames, error)
            return
        finally:
            # Forgotten at once: a result the scheduler still holds is computed again if its
            # worker dies, and that second run would store files that nobody records.
            future.release()
        if results["report"] and not running.reported:
            running.reported = True
            self.store.log_event(running.job.id, "warning", {"renderer": results["report"]})
        if not (chunk.draft or chunk.comparison):
            running.replan([frame["seconds"] for frame in results["frames"]], self.slots())
        for frame in results["frames"]:
            stored = stored_frame(frame)
            if chunk.draft:
                self.store.frame_draft(running.job.id, stored)
                continue
            replaced = self.store.frame_done(running.job.id, stored)
            self.metrics.frames.inc()
            self.metrics.frame_seconds.observe(frame["seconds"])
            if replaced:
                self.artifacts.frames.remove(replaced)
            failpoint("frame-recorded")

    def _end(self, running: RunningJob, status: JobStatus, error: str | None) -> None:
        """A job is over: what its chunks stored and no frame names goes, then its status."""
        self._running.pop(running.job.id, None)
        self.client.cancel(list(running.submitted))
        remove_unnamed(self.store, self.artifacts.frames, running.stored, f"job {running.job.id}")
        self._finish(running.job, running.request, status, error)

    def _finish(
        self, job: JobRow, request: JobCreate, status: JobStatus, error: str | None
    ) -> None:
        self.store.set_job_file_bytes(job.id, self.artifacts.job_bytes(job.id))
        self.store.finish(job.id, status, error)
        log.info("job %s %s", job.id, status.value, extra={"job_id": job.id})
        if self.on_end is not None:
            self.on_end(job, request, status, error)

    def canceled_in_queue(self, job: JobRow) -> None:
        """Tell ``on_end`` of a job canceled before it ran (the API cancels those itself)."""
        if self.on_end is not None:
            request = JobCreate.model_validate(self.store.request(job.id))
            self.on_end(job, request, JobStatus.canceled, None)

    # A job's steps

    def _prepare(self, job: JobRow, request: JobCreate) -> None:
        """Keyframes and USD for the job, published once; recorded last, so a crash redoes them."""
        self.store.set_activity(job.id, "computing keyframes and writing the USD")
        asset_id = asset_id_of(request.scene)
        scene = self.assets.scene(asset_id, job.owner) if asset_id else resolve_scene(request.scene)
        with staging(self.staging_dir, job.id) as folder:
            frames = write_motion(job.id, request, scene, folder, self.limits)
            failpoint("usd-written")
            self.artifacts.publish(job.id, folder)
        self.store.set_job_file_bytes(job.id, self.artifacts.job_bytes(job.id))
        self.store.prepare(job.id, frames)

    def _start(self, job: JobRow, request: JobCreate) -> RunningJob:
        """Prepare a job taken from the queue and split its outstanding frames into chunks."""
        if not job.prepared:
            self._prepare(job, request)
        options = request.render_options()
        frames = self.store.frames(job.id)
        pending = [f.index for f in frames if f.status != FrameStatus.done]
        chunks = plan_chunks(pending, self.slots(), options)
        running = RunningJob(
            job, request, self.artifacts.inputs(job.id), task_options(options), chunks
        )
        sheet = self.artifacts.key(job.id, COMPARISON_SHEET)
        if request.compare_modes and self.artifacts.store.size(sheet) is None:
            # Last: the job's own frames come first.
            chunks.append(Chunk(comparison_frames(len(frames)), comparison=True))
        undrafted = [f.index for f in frames if f.version is None]
        activity = f"rendering {len(pending)} frames in {len(chunks)} chunks"
        if request.progressive and undrafted:
            draft = draft_options(options)
            running.drafts = plan_chunks(undrafted, self.slots(), draft, draft=True)
            running.draft_options = task_options(draft)
            activity = f"drafting {len(undrafted)} frames, then {activity}"
        self.store.set_activity(job.id, activity)
        return running

    def _complete(self, running: RunningJob) -> None:
        """Every chunk has reported: previews for a job whose frames all rendered."""
        if running.failures:
            tries = f"{len(running.failures)} chunk(s) failed after {self.retries + 1} tries"
            self._end(running, JobStatus.failed, f"{tries}; first: {running.failures[0]}")
            return
        job_id = running.job.id
        self.store.set_activity(job_id, "making the contact sheet and the GIF")
        frames, fps = self.store.frames(job_id), running.request.animation.fps
        store_previews(self.artifacts, frames, job_id, fps, self.staging_dir)
        failpoint("previews-written")
        if running.request.dataset is not None:
            self.store.set_activity(job_id, "exporting the dataset")
            spec = running.request.dataset
            store_dataset(self.artifacts, frames, job_id, spec, self.staging_dir)
        self._end(running, JobStatus.succeeded, None)
