"""Downloads: the USD, the keyframes, frames one by one or zipped, and the previews.

Each streams from the store with ``Range`` and ``ETag``; ``?redirect=1`` answers with a
presigned URL instead where the store has them (S3). Each is counted as a download of its
job while it streams (:class:`~service.jobs.readers.JobReaders`): a job deleted meanwhile
keeps its files until the download ends, so no stream is cut short.
"""

from __future__ import annotations

import zipfile
from collections.abc import AsyncIterable, AsyncIterator, Callable, Iterator
from pathlib import PurePosixPath
from typing import Annotated, Any, TypeVar

from fastapi import APIRouter, Query, Request, Response
from fastapi import Path as PathParam
from fastapi.responses import StreamingResponse
from starlette.background import BackgroundTask

from ..jobs.models import FrameListed, FramePublic
from ..jobs.store import JobRow
from ..storage import Store
from .jobs import frame_public, frames_public
from .problems import Problem, problems
from .state import AppState, Job, State
from .stored import MEDIA_TYPES, stored_file

__all__ = ["VERSION_HEADER", "FrameIndex", "held", "rendered_frame", "router"]

_R = TypeVar("_R")

router = APIRouter(prefix="/v1/jobs/{job_id}", tags=["downloads"], responses=problems(404, 422))

Redirect = Annotated[
    bool,
    Query(
        description="Answer 307 with a presigned URL of the store (S3), for clients that fetch "
        "straight from it; a local store serves the file itself."
    ),
]


def download(media_type: str) -> dict[str, Any]:
    """A download route's documentation: its media type, and its errors of ``Range``."""
    ok = {200: {"content": {media_type: {}}, "description": "The file, or the part asked for."}}
    return {"response_class": Response, "responses": {**ok, **problems(400, 416)}}


async def _released(body: AsyncIterable[Any], release: Callable[[], None]) -> AsyncIterator[Any]:
    try:
        async for chunk in body:
            yield chunk
    finally:
        release()


def held(state: AppState, job: JobRow, answer: Callable[[], _R]) -> _R:
    """``answer()``, counted as a download of ``job`` until its body has been sent.

    Raises
    ------
    Problem
        404 when the job was deleted since it was looked up, or a file of it is gone.
    """
    release = state.readers.open(job.id)
    try:
        response = answer()
        # Asked after the answer was made from the job's rows: a delete committed before
        # this had begun shows here, one committed after it waits for the download.
        if state.store.get(job.id) is None:
            raise Problem(404, f"no job {job.id!r}")
    except FileNotFoundError:
        release()
        raise Problem(404, f"job {job.id}: the file is gone (the job was deleted)") from None
    except BaseException:
        release()
        raise
    if isinstance(response, StreamingResponse):
        response.body_iterator = _released(response.body_iterator, release)
        response.background = BackgroundTask(release)  # also for a body never begun
    else:
        release()
    return response


def _job_file(
    request: Request, job: JobRow, state: AppState, name: str, redirect: bool
) -> Response:
    key = state.artifacts.key(job.id, name)
    return held(
        state,
        job,
        lambda: stored_file(request, state.artifacts.store, key, name, redirect=redirect),
    )


@router.get("/animation.usda", **download("model/vnd.usda"))
def animation_usda(
    request: Request, job: Job, state: State, redirect: Redirect = False
) -> Response:
    """The USD animation (its scene is referenced from ``scenes/``; the zip has both)."""
    return _job_file(request, job, state, "animation.usda", redirect)


@router.get("/keyframes.json", **download("application/json"))
def keyframes_json(
    request: Request, job: Job, state: State, redirect: Redirect = False
) -> Response:
    """The keyframes document, as ``arcball-render keyframes`` prints it."""
    return _job_file(request, job, state, "keyframes.json", redirect)


@router.get("/contact-sheet.png", **download("image/png"))
def contact_sheet(request: Request, job: Job, state: State, redirect: Redirect = False) -> Response:
    """All frames side by side, labelled (once the job has succeeded)."""
    return _job_file(request, job, state, "contact-sheet.png", redirect)


@router.get("/compare-modes.png", **download("image/png"))
def compare_modes(request: Request, job: Job, state: State, redirect: Redirect = False) -> Response:
    """The drag under every mapping, one row each, the same frames in each column (a drag
    job that asked for ``compare_modes``, once it has succeeded)."""
    return _job_file(request, job, state, "compare-modes.png", redirect)


@router.get("/preview.gif", **download("image/gif"))
def preview(request: Request, job: Job, state: State, redirect: Redirect = False) -> Response:
    """An animated preview, 160 pixels on its long side (once the job has succeeded)."""
    return _job_file(request, job, state, "preview.gif", redirect)


@router.get("/dataset.zip", **download("application/zip"))
def dataset_zip(request: Request, job: Job, state: State, redirect: Redirect = False) -> Response:
    """The frames exported for NeRF and Gaussian splatting (a job that asked for ``dataset``,
    once it has succeeded): ``transforms.json`` (nerfstudio), ``transforms_train|val|test
    .json`` (NeRF-synthetic), ``colmap/*.txt``, ``images/``, ``masks/``, ``depth/`` (EXR in
    metres, 16-bit PNG in millimetres), ``normals/`` (camera space), ``points3D.ply``."""
    return _job_file(request, job, state, "dataset.zip", redirect)


@router.get(
    "/dataset/{name:path}",
    response_class=Response,
    responses={200: {"content": {"application/octet-stream": {}}, "description": "The file."}},
)
def dataset_file(job: Job, state: State, name: str) -> Response:
    """One file of the job's ``dataset.zip`` by its path there (``transforms.json``,
    ``images/frame_0000.png``, ``depth/frame_0000.exr`` …), read from the stored zip."""
    return held(state, job, lambda: _dataset_member(job, state, name))


def _dataset_member(job: JobRow, state: AppState, name: str) -> Response:
    store, key = state.artifacts.store, state.artifacts.key(job.id, "dataset.zip")
    if store.size(key) is None:
        raise Problem(404, f"job {job.id} has no dataset (it did not ask for one, or is not done)")
    file = store.open(key)
    archive = zipfile.ZipFile(file)
    try:
        member = archive.getinfo(name)
    except KeyError:
        archive.close()
        file.close()
        raise Problem(404, f"the dataset of job {job.id} has no file {name!r}") from None

    def read() -> Iterator[bytes]:
        with file, archive, archive.open(member) as data:
            while block := data.read(1 << 20):
                yield block

    media_type = MEDIA_TYPES.get(PurePosixPath(name).suffix, "application/octet-stream")
    headers = {"Content-Length": str(member.file_size)}
    return StreamingResponse(read(), media_type=media_type, headers=headers)


@router.get("/preview.mp4", **download("video/mp4"))
def preview_video(request: Request, job: Job, state: State, redirect: Redirect = False) -> Response:
    """The frames as an H.264 video at their size, at most 1 280 pixels on the long side (once
    the job has succeeded); ``Range`` is supported, so browsers can seek in it."""
    return _job_file(request, job, state, "preview.mp4", redirect)


@router.get("/frames", response_model=list[FrameListed])
def frames(job: Job, state: State) -> list[FrameListed]:
    """Every frame with its status and download links."""
    base = f"/v1/jobs/{job.id}/frames"
    return [
        FrameListed(
            **f.model_dump(),
            links={"exr": f"{base}/{f.index}.exr", "png": f"{base}/{f.index}.png"} if f.exr else {},
        )
        for f in frames_public(job, state)
    ]


def rendered_frame(job: JobRow, state: AppState, index: int) -> FramePublic:
    """Frame ``index`` of ``job``, once it has an EXR (a draft's or the final one's)."""
    row = state.store.frame(job.id, index)
    if row is None:
        raise Problem(404, f"job {job.id} has no frame {index} (it has {job.frames_total})")
    frame = frame_public(row)
    if frame.exr is None:
        raise Problem(404, f"frame {index} of job {job.id} is not rendered yet ({frame.status})")
    return frame


FrameIndex = Annotated[int, PathParam(ge=0, le=1_000_000)]


@router.get("/frames/{index}.exr", **download("image/x-exr"))
def frame_exr(
    request: Request, job: Job, state: State, index: FrameIndex, redirect: Redirect = False
) -> Response:
    """One frame as OpenEXR (``Range`` and ``ETag`` supported): the final frame once it
    exists, a progressive job's draft until then; ``X-Arcball-Frame-Version`` says which."""
    frame = rendered_frame(job, state, index)
    assert frame.exr is not None
    return _frame_file(request, state, job, frame, frame.exr, "exr", redirect)


@router.get("/frames/{index}.png", **download("image/png"))
def frame_png(
    request: Request, job: Job, state: State, index: FrameIndex, redirect: Redirect = False
) -> Response:
    """One frame as an sRGB PNG preview (its draft, or final, as for the EXR)."""
    frame = rendered_frame(job, state, index)
    if frame.png is None:
        raise Problem(404, f"frame {index} of job {job.id} has no PNG")
    return _frame_file(request, state, job, frame, frame.png, "png", redirect)


@router.get("/frames/{index}/thumb.png", **download("image/png"))
def frame_thumbnail(request: Request, job: Job, state: State, index: FrameIndex) -> Response:
    """A final frame's thumbnail (160 pixels on its long side, sRGB PNG): what lists show."""
    row = state.store.frame(job.id, index)
    if row is None or row.thumb is None:
        raise Problem(404, f"frame {index} of job {job.id} has no thumbnail (yet)")
    return _frame_file(request, state, job, frame_public(row), row.thumb, "thumb.png", False)


#: The header naming which version of a frame a download served.
VERSION_HEADER = "X-Arcball-Frame-Version"


def _frame_file(
    request: Request,
    state: AppState,
    job: JobRow,
    frame: FramePublic,
    digest: str,
    suffix: str,
    redirect: bool,
) -> Response:
    key = state.artifacts.frames.key(digest)
    name = f"frame.{frame.index:04d}.{suffix}"
    response = held(
        state,
        job,
        lambda: stored_file(request, state.artifacts.store, key, name, digest, redirect),
    )
    response.headers[VERSION_HEADER] = frame.version or "final"
    return response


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


def _zip_stream(store: Store, files: list[tuple[str, str]]) -> Iterator[bytes]:
    sink = _Chunks()
    with zipfile.ZipFile(sink, "w", compression=zipfile.ZIP_STORED) as archive:  # type: ignore[call-overload]
        for name, key in files:
            with store.open(key) as source, archive.open(name, "w", force_zip64=True) as entry:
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
def frames_zip(job: Job, state: State) -> Response:
    """The frames rendered so far, the USD with its scene and the keyframes, streamed (stored entries)."""
    return held(state, job, lambda: _frames_zip(job, state))


def _frames_zip(job: JobRow, state: AppState) -> StreamingResponse:
    artifacts = state.artifacts
    files = [
        (f"frames/frame.{f.index:04d}.exr", artifacts.frames.key(f.exr))
        for f in frames_public(job, state)
        if f.exr
    ]
    files += [(name, artifacts.key(job.id, name)) for name in artifacts.files(job.id)]
    headers = {"Content-Disposition": f'attachment; filename="{job.id}.zip"'}
    return StreamingResponse(
        _zip_stream(artifacts.store, files), media_type="application/zip", headers=headers
    )
