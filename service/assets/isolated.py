"""Work on an upload in a child process that the upload cannot take the server down with.

Checking and converting a hostile file can cost whatever its parsers make of it: gigabytes
for a few hundred bytes of glTF, minutes for a small USDA whose references fan out. The
prices in :mod:`service.assets.pricing` refuse what they can see before anything reads the
file; this module bounds the rest. Each piece of work runs in a process of its own, forked
from a server that has imported the readers once (so a fork costs milliseconds, not the
seconds an import would), with rlimits on its address space, CPU seconds, file size and
open files, and a wall-clock deadline after which it is killed. A child that hits a limit
is refused as an :class:`~service.assets.limits.AssetError` that names the limit; the
server's own memory never holds what the upload expands to.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import resource
import signal
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from .limits import AssetError

__all__ = ["ChildLimits", "run_isolated", "start_checker"]

T = TypeVar("T")

# The forkserver imports these once; every child is forked from it with them loaded.
_PRELOAD = ["service.assets.childinit"]
_MiB = 1 << 20
_context = multiprocessing.get_context("forkserver")
# The forkserver starts with the first child (its imports take seconds of a core, which a
# server that is never sent a model should not pay); start_checker() starts it sooner.
_context.set_forkserver_preload(_PRELOAD)


@dataclass(frozen=True)
class ChildLimits:
    """What one child may spend.

    Attributes
    ----------
    memory_bytes : int
        Address space the child may add to what it starts with (``RLIMIT_AS``).
    seconds : float
        Wall-clock seconds before the child is killed; its CPU seconds (``RLIMIT_CPU``) are
        bounded by the same figure.
    file_bytes : int
        The largest file it may write (``RLIMIT_FSIZE``).
    open_files : int
        Descriptors it may hold (``RLIMIT_NOFILE``).
    """

    memory_bytes: int = 2048 * _MiB
    seconds: float = 60.0
    file_bytes: int = 512 * _MiB
    open_files: int = 256


def start_checker() -> None:
    """Start the forkserver now (a second or two of imports), not on the first upload."""
    from multiprocessing import forkserver

    forkserver.ensure_running()


def _address_space() -> int:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[0]) * resource.getpagesize()


def _limit(kind: int, value: int) -> None:
    _soft, hard = resource.getrlimit(kind)
    value = value if hard == resource.RLIM_INFINITY else min(value, hard)
    resource.setrlimit(kind, (value, value if hard == resource.RLIM_INFINITY else hard))


def _child(
    sink: multiprocessing.connection.Connection,
    function: Callable[..., Any],
    args: tuple[Any, ...],
    kwargs: dict[str, Any],
    limits: ChildLimits,
) -> None:
    _limit(resource.RLIMIT_AS, _address_space() + limits.memory_bytes)
    _limit(resource.RLIMIT_CPU, max(1, int(limits.seconds + 0.999)))
    _limit(resource.RLIMIT_FSIZE, limits.file_bytes)
    _limit(resource.RLIMIT_NOFILE, limits.open_files)
    # A write past RLIMIT_FSIZE fails with EFBIG rather than killing the child.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        outcome: tuple[Any, ...] = ("ok", function(*args, **kwargs))
    except AssetError as exc:
        outcome = ("refused", str(exc), exc.status)
    except MemoryError:
        outcome = ("memory",)
    except BaseException as exc:  # a hostile file can make any parser raise
        reason = str(exc).strip().splitlines()[-1][:300] if str(exc).strip() else ""
        if "bad_alloc" in reason or "Cannot allocate memory" in reason:
            outcome = ("memory",)
        else:
            outcome = ("error", f"{type(exc).__name__}: {reason}".rstrip(": "))
    try:
        sink.send(outcome)
    except MemoryError:
        sink.send(("memory",))
    sink.close()


def _out_of_memory(limits: ChildLimits, what: str) -> AssetError:
    return AssetError(
        f"{what} needs more than {limits.memory_bytes // _MiB} MiB of memory, the limit "
        "(max_conversion_memory_bytes)",
        413,
    )


def _too_slow(limits: ChildLimits, what: str) -> AssetError:
    return AssetError(
        f"{what} takes longer than {limits.seconds:g} s, the limit (max_conversion_seconds)",
        413,
    )


def run_isolated(
    function: Callable[..., T],
    args: tuple[Any, ...],
    limits: ChildLimits,
    what: str,
    **kwargs: Any,
) -> T:
    """``function(*args, **kwargs)`` in a child process held to ``limits``; blocks until it
    ends.

    Parameters
    ----------
    function : callable
        A module-level function of a module the forkserver preloads (it is named to the
        child, which imports its module otherwise); its arguments and result must pickle.
    args : tuple
    limits : ChildLimits
    what : str
        What the work is, for errors: ``"checking model.glb"``.

    Raises
    ------
    AssetError
        What ``function`` raised; or, naming the limit, a child that ran out of memory or
        time (413), or died any other way (422).
    """
    source, sink = _context.Pipe(duplex=False)
    child = _context.Process(
        target=_child, args=(sink, function, args, kwargs, limits), daemon=True
    )
    child.start()
    sink.close()
    try:
        outcome = source.recv() if source.poll(limits.seconds + 1.0) else None
    except EOFError:
        outcome = None
    finally:
        if outcome is None and child.is_alive():
            child.kill()
        child.join(5)
        source.close()
    if outcome is None:
        if child.exitcode in (-signal.SIGXCPU, -signal.SIGKILL) or child.exitcode is None:
            raise _too_slow(limits, what)
        if child.exitcode in (-signal.SIGABRT, -signal.SIGSEGV, -signal.SIGBUS):
            # C++ readers abort on a failed allocation: the address space limit, most often.
            raise AssetError(
                f"{what} stopped (signal {-child.exitcode}): it ran out of its "
                f"{limits.memory_bytes // _MiB} MiB (max_conversion_memory_bytes), or the file "
                "crashed its reader",
                422,
            )
        raise AssetError(f"{what} stopped without an answer (exit {child.exitcode})", 422)
    kind = outcome[0]
    if kind == "ok":
        result: T = outcome[1]
        return result
    if kind == "refused":
        raise AssetError(outcome[1], outcome[2])
    if kind == "memory":
        raise _out_of_memory(limits, what)
    raise AssetError(f"{what}: cannot be read ({outcome[1]})", 422)
