"""Downloads: the USD, the keyframes, frames one by one or zipped, and the previews."""

from __future__ import annotations

import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

from fastapi import APIRouter
from fastapi import Path as PathParam
from fastapi.responses import FileResponse, StreamingResponse
from starlette.datastructures import Headers
from starlette.types import Message, Receive, Scope, Send

from ..jobs.models import FramePublic
from ..jobs.store import JobRow
from .jobs import frame_public, frames_public
from .problems import Problem, problem_response, problems
from .state import AppState, Job, State

__all__ = ["router"]

router = APIRouter(prefix="/v1/jobs/{job_id}", tags=["downloads"], responses=problems(404, 422))

MEDIA_TYPES = {
    ".usda": "model/vnd.usda",
    ".usdc": "model/vnd.usd",
    ".json": "application/json",
    ".exr": "image/x-exr",
    ".png": "image/png",
    ".gif": "image/gif",
}


class _File(FileResponse):
    """A file download whose Range errors are problem documents like every other error.

    Starlette answers a malformed or unsatisfiable ``Range`` itself, in plain text; this
    catches that answer on its way out and sends the problem document instead.
    """

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        refused: Message | None = None

        async def relay(message: Message) -> None:
            nonlocal refused
            if message["type"] == "http.response.start" and message["status"] in (400, 416):
                refused = message
            elif refused is None:
                await send(message)

        await super().__call__(scope, receive, relay)
        if refused is not None:
            status = int(refused["status"])
            extra = {k.decode(): v.decode() for k, v in refused.get("headers", [])}
            detail = (
                f"Range: {Headers(scope=scope).get('range')!r} is outside the file"
                + (f" ({extra['content-range']})" if "content-range" in extra else "")
                if status == 416
                else f"Range: {Headers(scope=scope).get('range')!r} is not a valid bytes range"
            )
            headers = (
                {"Content-Range": extra["content-range"]} if "content-range" in extra else None
            )
            response = problem_response(status, detail, scope.get("path", ""), headers=headers)
            await response(scope, receive, send)


def _file(path: Path, filename: str, etag: str | None = None) -> FileResponse:
    if not path.is_file():
        raise Problem(404, f"{filename} is not there yet")
    headers = {"ETag": f'"{etag}"'} if etag else None
    return _File(
        path,
        media_type=MEDIA_TYPES[Path(filename).suffix],
        filename=filename,
        headers=headers,
    )


def _job_file(job: JobRow, state: AppState, name: str) -> FileResponse:
    return _file(state.runner.job_dir(job.id) / name, name)


@router.get("/animation.usda", response_class=FileResponse)
def animation_usda(job: Job, state: State) -> FileResponse:
    """The USD animation (its scene is referenced from ``scenes/``; the zip has both)."""
    return _job_file(job, state, "animation.usda")


@router.get("/keyframes.json", response_class=FileResponse)
def keyframes_json(job: Job, state: State) -> FileResponse:
    """The keyframes document, as ``arcball-render keyframes`` prints it."""
    return _job_file(job, state, "keyframes.json")


@router.get("/contact-sheet.png", response_class=FileResponse)
def contact_sheet(job: Job, state: State) -> FileResponse:
    """All frames side by side, labelled (once the job has succeeded)."""
    return _job_file(job, state, "contact-sheet.png")


@router.get("/preview.gif", response_class=FileResponse)
def preview(job: Job, state: State) -> FileResponse:
    """An animated preview (once the job has succeeded)."""
    return _job_file(job, state, "preview.gif")


@router.get("/frames")
def frames(job: Job, state: State) -> list[dict[str, object]]:
    """Every frame with its status and download links."""
    base = f"/v1/jobs/{job.id}/frames"
    return [
        {
            **f.model_dump(),
            "links": {"exr": f"{base}/{f.index}.exr", "png": f"{base}/{f.index}.png"}
            if f.exr
            else {},
        }
        for f in frames_public(job, state)
    ]


def _frame(job: JobRow, state: AppState, index: int) -> FramePublic:
    row = state.store.frame(job.id, index)
    if row is None:
        raise Problem(404, f"job {job.id} has no frame {index} (it has {job.frames_total})")
    frame = frame_public(row)
    if frame.exr is None:
        raise Problem(404, f"frame {index} of job {job.id} is not rendered yet ({frame.status})")
    return frame


FrameIndex = Annotated[int, PathParam(ge=0, le=1_000_000)]


@router.get("/frames/{index}.exr", response_class=FileResponse, responses=problems(400, 416))
def frame_exr(job: Job, state: State, index: FrameIndex) -> FileResponse:
    """One frame as OpenEXR (``Range`` and ``ETag`` supported)."""
    frame = _frame(job, state, index)
    assert frame.exr is not None
    return _file(state.artifacts.path(frame.exr), f"frame.{index:04d}.exr", frame.exr)


@router.get("/frames/{index}.png", response_class=FileResponse, responses=problems(400, 416))
def frame_png(job: Job, state: State, index: FrameIndex) -> FileResponse:
    """One frame as an sRGB PNG preview."""
    frame = _frame(job, state, index)
    if frame.png is None:
        raise Problem(404, f"frame {index} of job {job.id} has no PNG")
    return _file(state.artifacts.path(frame.png), f"frame.{index:04d}.png", frame.png)


class _Chunks:
    """A write-only file whose writes are collected for streaming."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.offset = 0

    def write(self, data: bytes) -> int:
        self.parts.append(bytes(data))
        self.offset += len(data)
        return len(data)

    def tell(self) -> int:
        return self.offset

    def flush(self) -> None:
        pass

    def take(self) -> bytes:
        data, self.parts = b"".join(self.parts), []
        return data


def _zip_stream(files: list[tuple[str, Path]]) -> Iterator[bytes]:
    sink = _Chunks()
    with zipfile.ZipFile(sink, "w", compression=zipfile.ZIP_STORED) as archive:  # type: ignore[call-overload]
        for name, path in files:
            with path.open("rb") as source, archive.open(name, "w", force_zip64=True) as entry:
                for block in iter(lambda: source.read(1 << 20), b""):
                    entry.write(block)
                    yield sink.take()
        yield sink.take()
    yield sink.take()


@router.get(
    "/frames.zip",
    response_class=StreamingResponse,
    responses={200: {"content": {"application/zip": {}}}},
)
def frames_zip(job: Job, state: State) -> StreamingResponse:
    """The frames rendered so far, the USD with its scene and the keyframes, streamed (stored entries)."""
    folder = state.runner.job_dir(job.id)
    files = [
        (f"frames/frame.{f.index:04d}.exr", state.artifacts.path(f.exr))
        for f in frames_public(job, state)
        if f.exr
    ]
    files += [
        (str(p.relative_to(folder)), p)
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.name.startswith(".")
    ]
    headers = {"Content-Disposition": f'attachment; filename="{job.id}.zip"'}
    return StreamingResponse(_zip_stream(files), media_type="application/zip", headers=headers)
