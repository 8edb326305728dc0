"""What the runner counts as it works, for the service's ``/metrics``: frames rendered, the
seconds each took on its worker, and chunks started again (a failure, a lost worker).

The counters live in the registry the API serves; the runner only adds to them.
"""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Histogram

__all__ = ["FRAME_SECONDS_BUCKETS", "RunnerMetrics"]

#: From a thumbnail-sized frame (milliseconds) to a final one at a noise target (a minute).
FRAME_SECONDS_BUCKETS = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0)


class RunnerMetrics:
    """The runner's counters, in ``registry``."""

    def __init__(self, registry: CollectorRegistry) -> None:
        self.frames = Counter(
            "arcball_frames_rendered",
            "Frames rendered and recorded (final renders; a progressive job's drafts apart).",
            registry=registry,
        )
        self.frame_seconds = Histogram(
            "arcball_frame_seconds",
            "Seconds a recorded frame took to render on its worker.",
            buckets=FRAME_SECONDS_BUCKETS,
            registry=registry,
        )
        self.chunk_retries = Counter(
            "arcball_chunk_retries",
            "Chunks started again on a worker after a failure or a lost worker.",
            registry=registry,
        )
