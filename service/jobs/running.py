"""A running job as the runner holds it: its chunks waiting, on the cluster and failed."""

from __future__ import annotations

import statistics
from collections import deque
from dataclasses import asdict, dataclass, field
from typing import Any

from distributed import Future

from ..render import RenderOptions
from .artifacts import JobInputs
from .chunks import FRAME_FIXED_S, chunk_frames, frame_seconds
from .models import JobCreate
from .store import JobRow, StoredFrame

__all__ = ["Chunk", "RunningJob", "cut_chunks", "plan_chunks", "stored_frame", "task_options"]


@dataclass(frozen=True)
class Chunk:
    """Frames rendered together, as drafts (a progressive job's first look) or finals, or
    the frames of a drag job's mapping comparison (its ``compare-modes.png``)."""

    frames: list[int]
    draft: bool = False
    comparison: bool = False


@dataclass
class RunningJob:
    """A job with frames on the cluster; its drafts go before its finals."""

    job: JobRow
    request: JobCreate
    inputs: JobInputs
    options: dict[str, Any]
    waiting: deque[Chunk]
    drafts: deque[Chunk] = field(default_factory=deque)
    draft_options: dict[str, Any] = field(default_factory=dict)
    submitted: dict[Future, Chunk] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)
    # Digests its chunks said they were storing: what a chunk run twice may leave behind.
    stored: set[str] = field(default_factory=set)
    # Whether the renderer's report (what it could not translate) is in the job's log yet.
    reported: bool = False
    # The chunks a worker has begun, by frames and kind: a second start is a retry.
    started: set[tuple[tuple[int, ...], bool]] = field(default_factory=set)

    def first_start(self, frames: list[int], draft: bool | None) -> bool:
        """Record that a worker began this chunk; False if one had begun it before."""
        key = (tuple(frames), bool(draft))
        new = key not in self.started
        self.started.add(key)
        return new

    @property
    def rank(self) -> tuple[int, int, str]:
        """Which job's chunk goes next: highest priority, fewest in flight, oldest."""
        return -self.job.priority, len(self.submitted), self.job.created_at.isoformat()

    @property
    def outstanding(self) -> bool:
        """Whether any of its chunks waits or is on the cluster."""
        return bool(self.drafts or self.waiting or self.submitted)

    def replan(self, seconds: list[float], slots: int) -> None:
        """Cut the finals still waiting again, at the frame time a chunk measured (its frames'
        render ``seconds``): the estimate they were first cut by
        (:func:`~service.jobs.chunks.frame_seconds`) can be several times off on a given
        machine, and a chunk past ``MAX_CHUNK_S`` holds back progress, priorities and cancels."""
        frames = [f for chunk in self.waiting if not chunk.comparison for f in chunk.frames]
        if not frames or not seconds:
            return
        last = [chunk for chunk in self.waiting if chunk.comparison]
        per_frame = statistics.fmean(seconds) + FRAME_FIXED_S
        self.waiting = cut_chunks(frames, chunk_frames(len(frames), slots, per_frame))
        self.waiting.extend(last)

    def next_chunk(self) -> tuple[Chunk, dict[str, Any]]:
        """The chunk to submit next, and the options it renders with."""
        if self.drafts:
            return self.drafts.popleft(), self.draft_options
        return self.waiting.popleft(), self.options


def task_options(options: RenderOptions) -> dict[str, Any]:
    """Render options as a chunk's task takes them (plain data, sent to the workers)."""
    return {**asdict(options), "aovs": list(options.aovs)}


def plan_chunks(
    frames: list[int], slots: int, options: RenderOptions, draft: bool = False
) -> deque[Chunk]:
    """``frames`` in chunks sized for ``slots`` worker threads at these options."""
    return cut_chunks(frames, chunk_frames(len(frames), slots, frame_seconds(options)), draft)


def cut_chunks(frames: list[int], size: int, draft: bool = False) -> deque[Chunk]:
    """``frames`` in order, ``size`` a chunk (the last one may hold fewer)."""
    return deque(Chunk(frames[i : i + size], draft) for i in range(0, len(frames), size))


def stored_frame(result: dict[str, Any]) -> StoredFrame:
    """A frame as a chunk's task reported it (plain data), as the job store records it."""
    names = ("index", "exr", "png", "thumb", "sizes", "spp", "noise")
    return StoredFrame(*(result[name] for name in names))
