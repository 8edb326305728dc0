"""How many frames go in one Dask task: enough tasks for the cluster, few enough to pay off.

Each chunk pays a fixed cost before its first frame (fetching the job's inputs, opening the
stage, translating it into Mitsuba, the store's round trips). Three rules set its size:

- enough chunks to keep every worker thread busy: ``CHUNKS_PER_SLOT`` per thread, so the
  last chunks of a job still spread over the cluster and another job's frames can interleave;
- never so few frames that the fixed cost is more than ``MAX_OVERHEAD`` of the chunk's time;
- never more than ``MAX_CHUNK_S`` of work, since frames are recorded (progress shown, a cancel
  or a dead worker losing nothing more) a chunk at a time. This one wins over the last.

``benchmarks/bench_scale.py`` measures the fixed cost and the frame time on this machine;
the constants below come from it (see the README's benchmark section). A job's first chunks
are cut by :func:`frame_seconds`, an estimate that can be several times off on another
machine or scene; once a chunk has reported, the job's waiting chunks are cut again at the
frame time it measured (:meth:`~service.jobs.running.RunningJob.replan`).
"""

from __future__ import annotations

import math

from ..render import RenderOptions

__all__ = [
    "CHUNKS_PER_SLOT",
    "CHUNK_OVERHEAD_S",
    "IN_FLIGHT_PER_SLOT",
    "MAX_CHUNK_S",
    "MAX_OVERHEAD",
    "SECONDS_PER_SAMPLE",
    "SECONDS_PER_SAMPLE_BOUNCE",
    "chunk_frames",
    "frame_seconds",
]

#: Seconds a chunk costs before its first frame, measured (bench_scale, one worker thread).
CHUNK_OVERHEAD_S = 0.04

#: Seconds a frame costs whatever its size (writing its EXR, PNG and thumbnail), measured.
FRAME_FIXED_S = 0.01

#: Seconds per camera sample, and per sample and path bounce, on one worker thread while the
#: others render too (as a job's chunks do): a 64² 64-spp frame of the knot takes about
#: 0.36 s at max_depth 2 and 0.43 s at 6, since most paths end before the depth does.
SECONDS_PER_SAMPLE = 1.2e-6
SECONDS_PER_SAMPLE_BOUNCE = 6e-8

#: The most work one chunk holds, in seconds.
MAX_CHUNK_S = 2.0

#: Chunks per worker thread a job is split into.
CHUNKS_PER_SLOT = 2

#: Chunks kept in flight per worker thread: one running, one waiting to start at once.
IN_FLIGHT_PER_SLOT = 2

#: The largest share of a chunk's time its fixed cost may take.
MAX_OVERHEAD = 0.1


def frame_seconds(options: RenderOptions) -> float:
    """A rough frame time on one thread: pixels × samples × (1 + a little per bounce), × 2
    with AOVs."""
    passes = 2 if options.render_aovs else 1
    samples = options.width * options.height * options.spp
    per_sample = SECONDS_PER_SAMPLE + SECONDS_PER_SAMPLE_BOUNCE * options.max_depth
    return FRAME_FIXED_S + samples * per_sample * passes


def chunk_frames(frames: int, slots: int, seconds_per_frame: float) -> int:
    """Frames per chunk for ``frames`` frames on ``slots`` worker threads.

    Examples
    --------
    >>> chunk_frames(48, 2, 0.5)  # 4 chunks for 2 threads, each 6 s: cut to 2 s
    4
    >>> chunk_frames(48, 128, 3.0)  # a big cluster, slow frames: one frame each
    1
    >>> chunk_frames(48, 128, 0.05)  # fast frames: 8 pay off a 0.04 s overhead
    8
    >>> chunk_frames(48, 2, 0.01)  # tiny frames: 36 pay it off
    36
    """
    spread = math.ceil(frames / (max(slots, 1) * CHUNKS_PER_SLOT))
    payoff = math.ceil(CHUNK_OVERHEAD_S * (1 - MAX_OVERHEAD) / MAX_OVERHEAD / seconds_per_frame)
    most = max(1, math.floor(MAX_CHUNK_S / seconds_per_frame))
    return max(1, min(frames, most, max(spread, payoff)))
