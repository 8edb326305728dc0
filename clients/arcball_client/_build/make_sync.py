"""Make the synchronous client (``_client.py``) from the asynchronous one (``_async.py``).

The two clients make the same calls in the same order; only how they wait differs. So one
is written, and the other made from it as httpcore makes its own (with ``unasync``): drop
``await`` and ``async``, make ``Async`` names plain, and take file I/O from
:mod:`arcball_client._sync_io` instead of ``_async_io``. A few sentences of the docstrings
say what only the asynchronous client does; each has its synchronous wording below.

Run by the package's build (``_build/backend.py``) and by ``make``:
``python3 clients/arcball_client/_build/make_sync.py [--check]``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

__all__ = ["unasync"]

PACKAGE = Path(__file__).resolve().parents[1]
SOURCE, TARGET = PACKAGE / "_async.py", PACKAGE / "_client.py"

#: Names as the asynchronous client spells them, and as the synchronous one does.
NAMES = {
    "AsyncArcballClient": "ArcballClient",
    "AsyncClient": "Client",
    "AsyncBaseTransport": "BaseTransport",
    "AsyncIterator": "Iterator",
    "asynccontextmanager": "contextmanager",
    "__aenter__": "__enter__",
    "__aexit__": "__exit__",
    "aclose": "close",
    "aread": "read",
    "aiter_lines": "iter_lines",
    "aiter_bytes": "iter_bytes",
    "_async_io": "_sync_io",
}

#: Docstring wording that only the asynchronous client's is true of.
PHRASES = {
    '"""The asynchronous client of the arcball-render HTTP service.\n\n'
    "This file is the one source of both clients: ``_client.py`` (``ArcballClient``) is made from\n"
    "it by ``_build/make_sync.py`` (``await`` and ``async`` dropped, ``Async`` names made plain,\n"
    ":mod:`._async_io` swapped for :mod:`._sync_io`), when the package is built and by ``make``.\n"
    'Edit this file, never the other.\n"""': (
        '"""The synchronous client of the arcball-render HTTP service.\n\n'
        "Made from ``_async.py``, the one source of both clients, by ``_build/make_sync.py``, when\n"
        'the package is built and by ``make``. Never edit this file: edit ``_async.py``.\n"""'
    ),
    "from asyncio code.": "from any code.",
    "    Every method is a coroutine (``events`` and ``follow`` are async iterators), and every\n"
    "    file it reads or writes is read or written in a worker thread: the event loop never\n"
    "    waits on a disk.": "    Every method waits for the service's answer (``events`` and ``follow`` are iterators).",
    "``httpx.ASGITransport(app)`` talks to the service in the\n        same process": (
        "``starlette.testclient.TestClient(app)``'s transport talks to\n"
        "        the service in the same process"
    ),
}

_AWAIT = re.compile(r"\bawait\s+")
_ASYNC = re.compile(r"\basync\s+(?=(def|for|with)\b)")
_NAME = re.compile(r"\b(" + "|".join(map(re.escape, NAMES)) + r")\b")


def unasync(source: str) -> str:
    """The synchronous twin of the asynchronous client's source."""
    for asynchronous, synchronous in PHRASES.items():
        if asynchronous not in source:
            raise ValueError(f"_async.py no longer says {asynchronous[:40]!r}…: update PHRASES")
        source = source.replace(asynchronous, synchronous)
    source = _ASYNC.sub("", _AWAIT.sub("", source))
    return _NAME.sub(lambda match: NAMES[match.group(1)], source)


def main(arguments: list[str]) -> int:
    made = unasync(SOURCE.read_text(encoding="utf-8"))
    if "--check" in arguments:
        current = TARGET.exists() and TARGET.read_text(encoding="utf-8") == made
        if not current:
            print(f"{TARGET} is not made from {SOURCE.name}: run make", file=sys.stderr)
        return 0 if current else 1
    if not TARGET.exists() or TARGET.read_text(encoding="utf-8") != made:
        TARGET.write_text(made, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
