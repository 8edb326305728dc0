"""Named points in a job's life where the restart tests kill the service.

``ARCBALL_FAILPOINT=NAME`` makes the process SIGKILL itself when it reaches ``NAME``: the
hardest crash there is (no handler, no flush), at a place a test can name. Unset, a
failpoint is one dictionary lookup.
"""

from __future__ import annotations

import os
import signal
from typing import Literal

__all__ = ["FAILPOINTS", "Failpoint", "failpoint"]

Failpoint = Literal["keyframes-written", "usd-written", "frame-recorded", "previews-written"]
#: In the order a job reaches them: preparing (twice), rendering, making previews.
FAILPOINTS: tuple[Failpoint, ...] = (
    "keyframes-written",
    "usd-written",
    "frame-recorded",
    "previews-written",
)
ENV = "ARCBALL_FAILPOINT"


def failpoint(name: Failpoint) -> None:
    """Die here if ``ARCBALL_FAILPOINT`` names this point."""
    if os.environ.get(ENV) == name:
        os.kill(os.getpid(), signal.SIGKILL)
