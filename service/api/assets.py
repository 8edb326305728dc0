"""Uploaded models: ``POST /v1/assets`` and the routes that list, show, preview and delete them.

An upload first takes one of the checking slots (or is told to come back), so that a body is
never spooled for a check that could not run. The body is then read as it arrives into a
file under the data folder, counted against ``max_upload_bytes`` (a stalled body is ended at
the socket, :mod:`service.api.connections`); it is checked and normalised in a child process
held to the conversion limits (:mod:`service.assets.isolated`), and stored only once it has
passed everything. An upload cut off, stalled or refused leaves nothing behind.
"""

from __future__ import annotations

import shutil
import threading
import uuid
from collections.abc import AsyncGenerator
from dataclasses import dataclass
from datetime import datetime
from functools import lru_cache, partial
from pathlib import Path
from typing import Annotated, Any, Literal

import anyio
from fastapi import APIRouter, Query, Request, Response
from pydantic import BaseModel, ConfigDict, Field
from starlette.datastructures import UploadFile
from starlette.formparsers import MultiPartException, MultiPartParser

from ..assets import CONTENT_TYPES, AssetError, format_of, ingest
from ..assets.isolated import ChildLimits, run_isolated
from ..assets.previews import asset_preview
from ..jobs.assets import ASSET_PREFIX
from ..jobs.requests import TAG_PATTERN, Tag
from ..jobs.store import AssetRow
from ..usd.preview import DEFAULT_PREVIEW_TRIANGLES
from .catalog import PreviewMeshPublic, preview_public
from .problems import Problem, problems
from .state import Caller, RateLimited, State

__all__ = ["UPLOAD_PATH", "AssetPage", "AssetPublic", "router"]

UPLOAD_PATH = "/v1/assets"
router = APIRouter(prefix=UPLOAD_PATH, tags=["assets"])
_TAG = TAG_PATTERN.strip("^$")
_TAG_LIST = f"^{_TAG}(,{_TAG}){{0,19}}$"
# Checking an upload takes a core for up to seconds: at most two at once, the rest are told
# to come back rather than queued behind them.
_CHECKING = threading.BoundedSemaphore(2)
_MULTIPART = "multipart/form-data"


class AssetBounds(BaseModel):
    min: tuple[float, float, float]
    max: tuple[float, float, float]


class AssetPublic(BaseModel):
    """An uploaded model, as checked and normalised."""

    id: str = Field(description="SHA-256 of the stored, normalised package.")
    scene: str = Field(description="What a job or batch names it by: asset:ID.")
    name: str = Field(description="The file name it was uploaded under.")
    format: str
    bytes: int = Field(description="Bytes of the stored package.")
    source_bytes: int = Field(description="Bytes of the upload as sent.")
    triangles: int
    bounds: AssetBounds = Field(
        description="In metres, Y up, about the model's own origin (after normalisation)."
    )
    center: tuple[float, float, float] = Field(
        description="The bounds' centre: what the model turns about unless a job says "
        'pivot: "origin".'
    )
    up_axis: Literal["Y", "Z"] = Field(description="The up axis the file was read with.")
    meters_per_unit: float = Field(description="The units the file was read in.")
    tags: list[str] = Field(
        default_factory=list, description="The owner's labels: a catalogue batch picks by them."
    )
    warnings: list[str] = Field(description="What was dropped or changed, and why.")
    validation: list[str] = Field(
        description="OpenUSD's validators' findings on the normalised stage (informative)."
    )
    created_at: datetime
    links: dict[str, str]


class AssetPage(BaseModel):
    items: list[AssetPublic]
    total: int
    limit: int
    offset: int


def asset_public(row: AssetRow) -> AssetPublic:
    document = row.document
    base = f"{UPLOAD_PATH}/{row.id}"
    return AssetPublic(
        id=row.id,
        scene=f"{ASSET_PREFIX}{row.id}",
        name=row.name,
        created_at=row.created_at,
        links={"self": base, "preview_mesh": f"{base}/preview-mesh"},
        **{key: document[key] for key in AssetPublic.model_fields if key in document},
    )


@dataclass(frozen=True)
class _Upload:
    path: Path
    name: str
    media_type: str | None
    size: int


def _upload_body() -> dict[str, Any]:
    binary = {"schema": {"type": "string", "format": "binary"}}
    content: dict[str, Any] = {media: binary for media in CONTENT_TYPES}
    content["application/octet-stream"] = binary
    content[_MULTIPART] = {
        "schema": {
            "type": "object",
            "required": ["file"],
            "properties": {"file": {"type": "string", "format": "binary"}},
        }
    }
    return {"requestBody": {"required": True, "content": content}}


async def _receive(request: Request, path: Path, limit: int) -> int:
    """Write the body to ``path`` as it arrives; refuse it past ``limit`` bytes."""
    too_big = Problem(413, f"the upload is larger than {limit} bytes (max_upload_bytes)")
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > limit:
        raise too_big
    size = 0
    with path.open("wb") as file:
        async for chunk in request.stream():
            size += len(chunk)
            if size > limit:
                raise too_big
            file.write(chunk)
    return size


async def _file_part(request: Request, body: Path, folder: Path) -> tuple[Path, str, str | None]:
    """The one ``file`` part of a multipart body, written out: its path, name and type."""

    async def chunks() -> AsyncGenerator[bytes, None]:
        with body.open("rb") as file:
            while chunk := file.read(1 << 16):
                yield chunk

    try:
        form = await MultiPartParser(request.headers, chunks(), max_files=1, max_fields=4).parse()
    except MultiPartException as exc:
        message = f"body: not a multipart form with one file part ({exc.message})"
        raise Problem(422, message) from None
    part = form.get("file")
    if not isinstance(part, UploadFile):
        raise Problem(422, "body: the multipart form has no file part named 'file'")
    target = folder / "part"
    with target.open("wb") as sink:
        shutil.copyfileobj(part.file, sink)
    await form.close()
    return target, part.filename or "", part.content_type


def _child_limits(state: State) -> ChildLimits:
    limits = state.settings.limits
    return ChildLimits(
        memory_bytes=limits.max_conversion_memory_bytes,
        seconds=limits.max_conversion_seconds,
        file_bytes=2 * limits.max_upload_unpacked_bytes + limits.max_upload_bytes,
    )


async def _read(request: Request, folder: Path, name: str | None, limit: int) -> _Upload:
    """The upload written to ``folder``: the body, or the file part of a multipart form."""
    body = folder / "body"
    size = await _receive(request, body, limit)
    media = request.headers.get("content-type")
    if (media or "").split(";")[0].strip().lower() == _MULTIPART:
        body, filename, media = await _file_part(request, body, folder)
        name = name or filename
    return _Upload(body, Path(name or "upload").name, media, size)


def _checking_slot() -> None:
    if not _CHECKING.acquire(blocking=False):
        raise Problem(
            503, "other uploads are being checked; try again", headers={"Retry-After": "2"}
        )


async def _check(upload: _Upload, folder: Path, state: State, **options: Any) -> Any:
    """The upload checked and normalised in a child process, or a problem that says why not."""
    try:
        fmt = format_of(upload.name, upload.media_type)
        folder.mkdir()
        limits = state.settings.limits.ingest_limits()
        args = (upload.path, upload.name, fmt, folder, limits)
        what = f"checking {upload.name}"
        work = partial(run_isolated, ingest, args, _child_limits(state), what, **options)
        return await anyio.to_thread.run_sync(work)
    except AssetError as exc:
        errors = [{"path": "body", "message": str(exc)}]
        raise Problem(exc.status, str(exc), errors=errors) from None


@router.post(
    "",
    status_code=201,
    response_model=AssetPublic,
    responses=problems(409, 413, 415, 422, 429, 503, 507),
    openapi_extra=_upload_body(),
)
async def upload_asset(
    request: Request,
    state: State,
    caller: RateLimited,
    response: Response,
    name: Annotated[
        str | None,
        Query(max_length=255, description="The file's name, when the body is the file alone."),
    ] = None,
    up_axis: Annotated[
        Literal["Y", "Z"] | None, Query(description="Override the file's up axis.")
    ] = None,
    meters_per_unit: Annotated[
        float | None,
        Query(gt=0, le=1e6, description="Override the file's units (OBJ, STL, PLY have none)."),
    ] = None,
    tags: Annotated[
        str | None,
        Query(
            max_length=1300,
            pattern=_TAG_LIST,
            description="Comma-separated labels (at most 20, each 1–64 of A-Z a-z 0-9 _ . : -).",
        ),
    ] = None,
) -> AssetPublic:
    """Upload a model: USD (.usdz, .usda, .usdc, .usd), a .zip of a USD with what it
    references, glTF (.glb, or .gltf in a zip), OBJ (+ MTL and textures in a zip), STL or PLY.

    Send the file as the body with its ``Content-Type`` (``model/gltf-binary``, …; or
    ``application/octet-stream`` with ``?name=model.glb``), or as the ``file`` part of a
    multipart form. The same bytes uploaded again give the same asset.
    """
    _checking_slot()
    folder = state.settings.data_dir / "uploads" / uuid.uuid4().hex
    try:
        folder.mkdir(parents=True)
        upload = await _read(request, folder, name, state.settings.limits.max_upload_bytes)
        options = {"up_axis": up_axis, "meters_per_unit": meters_per_unit}
        asset = await _check(upload, folder / "work", state, **options)
        known = state.assets.get(asset.id, caller.name) is not None
        try:
            labels = None if tags is None else list(dict.fromkeys(tags.split(",")))
            row = await anyio.to_thread.run_sync(
                state.assets.add, asset, caller.name, upload.name, upload.size, labels
            )
        except AssetError as exc:
            headers = {"Retry-After": "2"} if exc.status in (409, 429) else None
            raise Problem(exc.status, str(exc), headers=headers) from None
    finally:
        _CHECKING.release()
        await anyio.to_thread.run_sync(partial(shutil.rmtree, folder, ignore_errors=True))
    response.status_code = 200 if known else 201
    response.headers["Location"] = f"{UPLOAD_PATH}/{row.id}"
    return asset_public(row)


def _asset(state: State, caller: Caller, asset_id: str) -> AssetRow:
    row = state.assets.get(asset_id, None if caller.admin else caller.name)
    if row is None:
        raise Problem(404, f"no asset {asset_id!r}")
    return row


@router.get("", response_model=AssetPage)
def list_assets(
    state: State,
    caller: Caller,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=2**31)] = 0,
    tag: Annotated[str | None, Query(pattern=TAG_PATTERN, description="Only these.")] = None,
) -> AssetPage:
    """The caller's uploaded models (an admin's: everyone's), newest first; ``tag``: the
    caller's own with that tag, oldest first."""
    if tag is not None:
        tagged = state.assets.select(caller.name, [], [tag])
        rows, total = tagged[offset : offset + limit], len(tagged)
    else:
        rows, total = state.assets.list(None if caller.admin else caller.name, limit, offset)
    return AssetPage(items=[asset_public(r) for r in rows], total=total, limit=limit, offset=offset)


class AssetUpdate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    tags: list[Tag] = Field(max_length=20, description="Replace the asset's tags.")


@router.patch("/{asset_id}", response_model=AssetPublic, responses=problems(404, 422))
def update_asset(
    state: State, caller: RateLimited, asset_id: str, update: AssetUpdate
) -> AssetPublic:
    """Replace the tags of one of the caller's models."""
    row = state.assets.retag(asset_id, caller.name, list(dict.fromkeys(update.tags)))
    if row is None:
        raise Problem(404, f"no asset {asset_id!r}")
    return asset_public(row)


@router.get("/{asset_id}", response_model=AssetPublic, responses=problems(404))
def get_asset(state: State, caller: Caller, asset_id: str) -> AssetPublic:
    """One uploaded model."""
    return asset_public(_asset(state, caller, asset_id))


@lru_cache(maxsize=16)
def _preview(asset_id: str, package: Path, max_triangles: int, limits: ChildLimits) -> Any:
    # The package is named by its content: one id always previews the same. Simplifying a
    # model costs what the model costs, so it runs in a child held to the conversion limits.
    with _CHECKING:
        what = f"the preview of asset {asset_id[:12]}"
        return run_isolated(asset_preview, (asset_id, package, max_triangles), limits, what)


@router.get(
    "/{asset_id}/preview-mesh", response_model=PreviewMeshPublic, responses=problems(404, 422)
)
def get_asset_preview_mesh(
    state: State,
    caller: Caller,
    asset_id: str,
    max_triangles: Annotated[int, Query(ge=100, le=50_000)] = DEFAULT_PREVIEW_TRIANGLES,
) -> PreviewMeshPublic:
    """A simplified copy of the model framed by the auto camera, as the scenes' preview-mesh."""
    row = _asset(state, caller, asset_id)
    try:
        mesh = _preview(row.id, state.assets.package(row), max_triangles, _child_limits(state))
    except AssetError as exc:
        raise Problem(exc.status, str(exc)) from None
    return preview_public(mesh, f"{ASSET_PREFIX}{row.id}")


@router.delete("/{asset_id}", status_code=204, responses=problems(404, 409))
def delete_asset(state: State, caller: Caller, asset_id: str) -> Response:
    """Delete an uploaded model; 409 while a queued or running job of its owner uses it.

    Finished jobs keep their own copy, so they download as before.
    """
    row = _asset(state, caller, asset_id)
    users = state.assets.delete(row.id, row.owner)
    if users:
        raise Problem(409, f"asset {asset_id}: {users} queued or running job(s) use it")
    return Response(status_code=204)
