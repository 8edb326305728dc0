"""A running job's chunks: planned from the frame-time estimate, then cut again to the time a
worker measured (plain data: no cluster needed)."""

from __future__ import annotations

from collections import deque

from service.jobs.chunks import MAX_CHUNK_S, chunk_frames, frame_seconds
from service.jobs.models import JobCreate
from service.jobs.running import Chunk, RunningJob, plan_chunks

KNOT = JobCreate.model_validate(
    {
        "turntable": {"frames": 300},
        "scene": "knot",
        "render": {"width": 64, "height": 64, "spp": 64},
    }
)


def _running(waiting: deque[Chunk]) -> RunningJob:
    return RunningJob(None, KNOT, None, {}, waiting)  # type: ignore[arg-type]


def test_a_slow_scene_is_cut_into_chunks_its_measured_frames_fill() -> None:
    options = KNOT.render_options()
    planned = plan_chunks(list(range(300)), 2, options)
    estimate = frame_seconds(options)
    assert len(planned[0].frames) * estimate <= MAX_CHUNK_S  # as the estimate sees it
    measured = 0.3  # what a worker took for each of the knot's frames
    assert len(planned[0].frames) * measured > 2 * MAX_CHUNK_S  # a chunk of over 4 s, really
    running = _running(planned)
    first = running.waiting.popleft()  # submitted, and reported
    running.resize(measured, 2)
    sizes = [len(c.frames) for c in running.waiting]
    assert max(sizes) == chunk_frames(300 - len(first.frames), 2, measured)
    assert max(sizes) * measured <= MAX_CHUNK_S
    frames = [f for c in running.waiting for f in c.frames]
    assert frames == list(range(len(first.frames), 300))  # none lost, none twice, in order
    assert running.measured


def test_drafts_and_the_comparison_keep_their_chunks() -> None:
    waiting = deque(
        [
            Chunk([0, 1, 2, 3]),
            Chunk([4, 5, 6, 7]),
            Chunk([8], draft=True),
            Chunk([0], comparison=True),
        ]
    )
    running = _running(waiting)
    running.resize(1.5, 2)  # a frame each
    kinds = [(c.frames, c.draft, c.comparison) for c in running.waiting]
    assert kinds[:8] == [([i], False, False) for i in range(8)]
    assert kinds[8:] == [([8], True, False), ([0], False, True)]


def test_fast_frames_are_gathered_into_fewer_chunks() -> None:
    running = _running(deque(Chunk([i]) for i in range(48)))
    running.resize(0.001, 2)
    assert len(running.waiting) < 48
    assert [f for c in running.waiting for f in c.frames] == list(range(48))
