"""A stored file as an HTTP answer: streamed from the store, with ``Range``, ``ETag`` and an
optional redirect to a presigned URL."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import IO
from urllib.parse import quote

from fastapi import Request
from fastapi.responses import RedirectResponse, Response, StreamingResponse

from ..storage import Store
from .problems import Problem

__all__ = ["MEDIA_TYPES", "REDIRECT_SECONDS", "byte_range", "stored_file"]

MEDIA_TYPES = {
    ".usda": "model/vnd.usda",
    ".usdc": "model/vnd.usd",
    ".json": "application/json",
    ".exr": "image/x-exr",
    ".png": "image/png",
    ".gif": "image/gif",
    ".mp4": "video/mp4",
    ".zip": "application/zip",
    ".txt": "text/plain; charset=utf-8",
}

#: How long a presigned URL stays valid.
REDIRECT_SECONDS = 900

_BLOCK = 1 << 20


def byte_range(header: str, size: int) -> tuple[int, int] | None:
    """``(start, stop)`` of a ``Range: bytes=…`` header on a file of ``size`` bytes.

    None for several ranges: the whole file is served, as RFC 9110 allows.

    Raises
    ------
    Problem
        400 for a header that is not one bytes range, 416 for one outside the file.
    """
    units, _, spec = header.partition("=")
    if units.strip().lower() != "bytes" or not spec.strip():
        raise Problem(400, f"Range: {header!r} is not a valid bytes range")
    if "," in spec:
        return None
    first, dash, last = (part.strip() for part in spec.partition("-"))
    if not dash or not (first or last) or not (first + last).isdigit() or len(first + last) > 30:
        raise Problem(400, f"Range: {header!r} is not a valid bytes range")
    if first:
        start, stop = int(first), min(int(last) + 1, size) if last else size
    else:
        start, stop = max(size - int(last), 0), size
    if start >= size or (not first and int(last) == 0):
        raise Problem(
            416,
            f"Range: {header!r} is outside the file (bytes */{size})",
            headers={"Content-Range": f"bytes */{size}"},
        )
    if stop <= start:
        raise Problem(
            400, f"Range: {header!r} is not a valid bytes range (it ends before it starts)"
        )
    return start, stop


def _read(file: IO[bytes], start: int, stop: int) -> Iterator[bytes]:
    with file:
        file.seek(start)
        left = stop - start
        while left > 0:
            block = file.read(min(_BLOCK, left))
            if not block:
                return
            left -= len(block)
            yield block


def stored_file(
    request: Request,
    store: Store,
    key: str,
    filename: str,
    etag: str | None = None,
    redirect: bool = False,
) -> Response:
    """The file at ``key`` as a download named ``filename``.

    Raises
    ------
    Problem
        404 while the file is not there, 400 or 416 for a bad ``Range``.
    """
    size = store.size(key)
    if size is None:
        raise Problem(404, f"{filename} is not there yet")
    headers = {
        "Accept-Ranges": "bytes",
        "Content-Disposition": f"attachment; filename*=utf-8''{quote(filename)}",
    }
    if etag:
        headers["ETag"] = f'"{etag}"'
        if request.headers.get("if-none-match") == headers["ETag"]:
            return Response(status_code=304, headers=headers)
    if redirect and (url := store.presign(key, REDIRECT_SECONDS, filename)):
        return RedirectResponse(url, status_code=307)
    media_type = MEDIA_TYPES[Path(filename).suffix]
    span = byte_range(request.headers["range"], size) if "range" in request.headers else None
    status, (start, stop) = (206, span) if span else (200, (0, size))
    if span:
        headers["Content-Range"] = f"bytes {start}-{stop - 1}/{size}"
    headers["Content-Length"] = str(stop - start)
    # HEAD is answered by the middleware (service.api.head), which ends the answer after its head.
    body = _read(store.open(key), start, stop)
    return StreamingResponse(body, status_code=status, media_type=media_type, headers=headers)
