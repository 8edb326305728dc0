"""A Dask preload for the worker processes of the embedded cluster.

Ctrl-C in a terminal sends SIGINT to every process of the group, workers included, and each
would die printing a traceback while the server stops them in order anyway (its job back in
the queue first). The workers leave SIGINT to the server.

A worker's first chunk would otherwise begin with seconds of work that no job needs to wait
for: importing the renderer (Mitsuba, Dr.Jit, USD) and probing the Mitsuba variant in a
child process. A thread does it as the worker starts, while the server is still importing
its own modules on the other core, so the worker registers as soon as before and the first
chunk finds it done (or waits on the import it is already running).
"""

from __future__ import annotations

import contextlib
import faulthandler
import io
import signal
import threading
from typing import Any

__all__ = ["dask_setup"]


def dask_setup(worker: Any) -> None:
    """Called by Dask as the worker starts."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(io.UnsupportedOperation):  # as the server: its stacks
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    threading.Thread(target=_warm_up, name="arcball-warm-up", daemon=True).start()


def _warm_up() -> None:
    # The module a chunk's task unpickles into (USD with it), then the renderer and the
    # variant every frame renders with: a chunk that comes meanwhile waits for each.
    from . import tasks

    tasks.load_renderer()
