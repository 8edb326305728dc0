"""A Dask preload for the worker processes of the embedded cluster.

Ctrl-C in a terminal sends SIGINT to every process of the group, workers included, and each
would die printing a traceback while the server stops them in order anyway (its job back in
the queue first). The workers leave SIGINT to the server.
"""

from __future__ import annotations

import signal
import threading
from typing import Any

__all__ = ["dask_setup"]


def dask_setup(worker: Any) -> None:
    """Called by Dask as the worker starts."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
