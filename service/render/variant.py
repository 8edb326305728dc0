"""Choosing the Mitsuba variant: ``llvm_ad_rgb`` when its LLVM works, else ``scalar_rgb``.

Dr.Jit's LLVM backend needs a recent LLVM: Debian's LLVM 14 and 15 abort the process
("Cannot select ... fminimum") instead of raising, so the choice is made by a probe in a
child process before this process loads the variant. A probe that passed is remembered on
disk (``~/.cache/arcball-render``, or under ``XDG_CACHE_HOME``) for the same variant,
library and Mitsuba, so that each worker and command does not pay the child's 0.4 s again.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import threading
import warnings
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

__all__ = [
    "DEFAULT_VARIANT",
    "FALLBACK_VARIANT",
    "LLVM_CANDIDATES",
    "is_scalar",
    "probe_variant",
    "register_plugin",
    "select_variant",
]

DEFAULT_VARIANT = "llvm_ad_rgb"
FALLBACK_VARIANT = "scalar_rgb"
#: Where Debian's libllvm19 (installed by ``make``) puts the library.
LLVM_CANDIDATES = (
    Path("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"),
    Path("/usr/lib/aarch64-linux-gnu/libLLVM.so.19.1"),
)

# dr.minimum is where a too-old LLVM aborts ("Cannot select ... fminimum").
_PROBE = """
import drjit as dr, mitsuba as mi
mi.set_variant({variant!r})
total = dr.sum(dr.minimum(dr.sqrt(dr.arange(mi.Float, 64)), 5.0))[0]
print("ok" if abs(total - 275.634) < 0.01 else total)
"""


_registered: set[tuple[str, str]] = set()
_selecting = threading.Lock()


def is_scalar(mi: Any) -> bool:
    """Whether the variant now set is a scalar one (no Dr.Jit arrays: the fallback)."""
    return str(mi.variant()).startswith("scalar")


def register_plugin(
    name: str, register: Callable[..., None], make_class: Callable[[], Any]
) -> None:
    """Register the Python plugin ``name`` with Mitsuba (``register``: ``mi.register_*``) for
    the variant now set, once per variant: ``make_class`` defines its class for that
    variant, whose base classes it depends on."""
    import mitsuba as mi

    key = (str(mi.variant()), name)
    if key in _registered:
        return
    plugin = make_class()
    register(name, lambda props: plugin(props))
    _registered.add(key)


def _probe_marker(variant: str, mitsuba_version: str) -> Path | None:
    """Where a passed probe of ``variant`` with this library and Mitsuba is remembered."""
    try:
        library = Path(os.environ["DRJIT_LIBLLVM_PATH"]).resolve(strict=True)
        stat = library.stat()
        cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    except (KeyError, OSError, RuntimeError):  # RuntimeError: a user without a home
        return None  # no library to probe, or nowhere to remember it
    key = f"{variant}|{library}|{stat.st_size}|{stat.st_mtime_ns}|{mitsuba_version}"
    return cache / "arcball-render" / f"llvm-probe-{hashlib.sha256(key.encode()).hexdigest()[:16]}"


def _probe_remembered(variant: str, mitsuba_version: str) -> bool:
    """:func:`probe_variant`, skipped where the same probe has passed before."""
    marker = _probe_marker(variant, mitsuba_version)
    if marker is not None and marker.is_file():
        return True
    if not probe_variant(variant):
        return False
    if marker is not None:
        try:  # a cache that cannot be written only costs the next process its probe
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.touch()
        except OSError:
            pass
    return True


def _ensure_llvm_path() -> None:
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return
    for candidate in LLVM_CANDIDATES:
        if candidate.is_file():
            os.environ["DRJIT_LIBLLVM_PATH"] = str(candidate)
            return


def probe_variant(variant: str, timeout_s: float = 120.0) -> bool:
    """Whether ``variant`` loads and runs a kernel, tried in a child process."""
    try:
        result = subprocess.run(
            [sys.executable, "-c", _PROBE.format(variant=variant)],
            capture_output=True,
            text=True,
            timeout=timeout_s,
            env=os.environ.copy(),
        )
    except subprocess.TimeoutExpired:
        return False
    return result.returncode == 0 and result.stdout.strip().endswith("ok")


def select_variant(preferred: str = DEFAULT_VARIANT) -> str:
    """The variant to render with, set in this process: ``preferred`` if it works.

    LLVM variants are probed first (pointing ``DRJIT_LIBLLVM_PATH`` at Debian's libllvm19
    when it is unset); if the probe fails, ``scalar_rgb`` is used with a warning. Threads
    that ask at once wait for the first one's probe.
    """
    with _selecting:
        return _select_variant(preferred)


@cache
def _select_variant(preferred: str) -> str:
    import mitsuba as mi

    chosen = preferred
    if preferred.startswith("llvm_"):
        _ensure_llvm_path()
        if not _probe_remembered(preferred, str(mi.__version__)):
            warnings.warn(
                f"Mitsuba variant {preferred} does not run here (no working LLVM: install libllvm19 and set "
                f"DRJIT_LIBLLVM_PATH); rendering with {FALLBACK_VARIANT}, several times slower",
                RuntimeWarning,
                stacklevel=3,
            )
            chosen = FALLBACK_VARIANT
    mi.set_variant(chosen)
    return chosen
