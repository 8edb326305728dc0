"""What the asynchronous client does off its event loop: every file read, write, hash and
rename runs in a worker thread, so that the loop never waits on a disk.

:mod:`._sync_io` has the same names, done in place: the synchronous client is made from the
asynchronous one's source, and these are what differ.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable, Iterator
from typing import ParamSpec, TypeVar

__all__ = ["iterate", "offload", "sleep"]

P = ParamSpec("P")
T = TypeVar("T")

sleep = asyncio.sleep


async def offload(function: Callable[P, T], *args: P.args, **kwargs: P.kwargs) -> T:
    """``function(*args, **kwargs)`` in a worker thread."""
    return await asyncio.to_thread(function, *args, **kwargs)


async def iterate(blocks: Iterator[bytes]) -> AsyncIterator[bytes]:
    """A blocking iterator (a file read in chunks), each step in a worker thread."""
    try:
        while (block := await asyncio.to_thread(next, blocks, None)) is not None:
            yield block
    finally:
        close = getattr(blocks, "close", None)
        if close is not None:
            await asyncio.to_thread(close)
