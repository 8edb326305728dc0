"""The synchronous client's file I/O, done in place: the same names as :mod:`._async_io`."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import ParamSpec, TypeVar

__all__ = ["iterate", "offload", "sleep"]

P = ParamSpec("P")
T = TypeVar("T")

sleep = time.sleep


def offload(function: Callable[P, T], *args: P.args, **kwargs: P.kwargs) -> T:
    """``function(*args, **kwargs)``, here and now."""
    return function(*args, **kwargs)


def iterate(blocks: Iterator[bytes]) -> Iterator[bytes]:
    """The iterator itself."""
    return blocks
