"""Every request the clients make, built once: a method, a path, a body, and how to read the
answer. :class:`~arcball_client.ArcballClient` and :class:`~arcball_client.AsyncArcballClient`
send the same calls, each over its own transport."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

import httpx
from pydantic import TypeAdapter

from ._errors import ArcballError
from ._models import Asset, AssetPage, Batch, Event, Frame, Job, JobPage, Limits, Usage
from ._types import Action

__all__ = [
    "CHUNK_BYTES",
    "DEFAULT_SERVER",
    "FINISHED",
    "MAX_WAIT_S",
    "Call",
    "EventLines",
    "checked",
    "connection",
    "file_chunks",
    "resume_from",
]

T = TypeVar("T")

#: The service ``make run`` starts; ``ARCBALL_SERVER`` overrides it.
DEFAULT_SERVER = "http://127.0.0.1:8000"

#: Bytes read from disk at a time for an upload.
CHUNK_BYTES = 1 << 16

#: The longest ``Retry-After`` (seconds) a client waits out by itself on a 429 or 503.
MAX_WAIT_S = 30.0

FINISHED = ("succeeded", "failed", "canceled")

#: A job's own files, each fetched where it exists: the last two only for jobs that asked.
PREVIEWS = (
    "animation.usda",
    "keyframes.json",
    "contact-sheet.png",
    "preview.gif",
    "preview.mp4",
    "compare-modes.png",
    "dataset.zip",
)

_FRAMES = TypeAdapter(list[Frame])


def connection(base_url: str | None, token: str | None) -> tuple[str, dict[str, str]]:
    """The base URL and headers of a client: arguments first, then ``ARCBALL_SERVER`` and
    ``ARCBALL_TOKEN``."""
    url = (base_url or os.environ.get("ARCBALL_SERVER") or DEFAULT_SERVER).rstrip("/")
    token = token or os.environ.get("ARCBALL_TOKEN")
    return url, ({"Authorization": f"Bearer {token}"} if token else {})


def _model(kind: Any) -> Callable[[httpx.Response], Any]:
    return lambda response: kind.model_validate(response.json())


@dataclass(frozen=True)
class Call(Generic[T]):
    """One request and how to read its answer."""

    method: str
    path: str
    read: Callable[[httpx.Response], T]
    body: Any = None
    params: dict[str, Any] = field(default_factory=dict)
    headers: dict[str, str] = field(default_factory=dict)
    #: A file sent as the body, streamed from disk by the client that sends the call.
    body_file: Path | None = None

    def arguments(self) -> dict[str, Any]:
        """``httpx`` keywords for everything but an upload's body."""
        extra: dict[str, Any] = {"params": self.params, "headers": self.headers}
        return extra if self.body is None else {**extra, "json": self.body}

    # The routes

    @staticmethod
    def submit(path: str, body: Mapping[str, Any], key: str | None, kind: Any) -> Call[Any]:
        """A submission; the key makes sending it again safe (the same job answers)."""
        headers = {"Idempotency-Key": key} if key else {}
        return Call("POST", path, _model(kind), dict(body), headers=headers)

    @staticmethod
    def drag(
        drag: Mapping[str, Any], scene: str, key: str | None, settings: Mapping[str, Any]
    ) -> Call[Job]:
        return Call.submit("/v1/jobs", {"drag": dict(drag), "scene": scene, **settings}, key, Job)

    @staticmethod
    def turntable(
        scene: str,
        turntable: Mapping[str, Any] | None,
        key: str | None,
        settings: Mapping[str, Any],
    ) -> Call[Job]:
        body = {"turntable": dict(turntable or {}), "scene": scene, **settings}
        return Call.submit("/v1/jobs", body, key, Job)

    @staticmethod
    def orbit(
        scene: str,
        orbit: Mapping[str, Any] | None,
        key: str | None,
        settings: Mapping[str, Any],
    ) -> Call[Job]:
        body = {"orbit": dict(orbit or {}), "scene": scene, **settings}
        return Call.submit("/v1/jobs", body, key, Job)

    @staticmethod
    def views(
        scene: str, views: Mapping[str, Any], key: str | None, settings: Mapping[str, Any]
    ) -> Call[Job]:
        body = {"views": dict(views), "scene": scene, **settings}
        return Call.submit("/v1/jobs", body, key, Job)

    @staticmethod
    def batch(scenes: list[str], key: str | None, settings: Mapping[str, Any]) -> Call[Batch]:
        return Call.submit("/v1/batches", {"scenes": scenes, **settings}, key, Batch)

    @staticmethod
    def job(job_id: str) -> Call[Job]:
        return Call("GET", f"/v1/jobs/{job_id}", _model(Job))

    @staticmethod
    def jobs(status: str | None, limit: int, offset: int) -> Call[JobPage]:
        params: dict[str, Any] = {"limit": limit, "offset": offset}
        if status:
            params["status"] = status
        return Call("GET", "/v1/jobs", _model(JobPage), params=params)

    @staticmethod
    def get_batch(batch_id: str) -> Call[Batch]:
        return Call("GET", f"/v1/batches/{batch_id}", _model(Batch))

    @staticmethod
    def frames(job_id: str) -> Call[list[Frame]]:
        return Call("GET", f"/v1/jobs/{job_id}/frames", lambda r: _FRAMES.validate_python(r.json()))

    @staticmethod
    def action(job_id: str, action: Action) -> Call[Job]:
        return Call("POST", f"/v1/jobs/{job_id}/{Action(action).value}", _model(Job))

    @staticmethod
    def priority(job_id: str, priority: int) -> Call[Job]:
        return Call("PATCH", f"/v1/jobs/{job_id}", _model(Job), {"priority": priority})

    @staticmethod
    def delete(job_id: str) -> Call[None]:
        return Call("DELETE", f"/v1/jobs/{job_id}", lambda response: None)

    @staticmethod
    def upload(path: str | os.PathLike[str], options: Mapping[str, Any]) -> Call[Asset]:
        """The file as the body, its format named by its file name."""
        source = Path(path)
        params = {"name": source.name, **{k: v for k, v in options.items() if v is not None}}
        headers = {"Content-Type": "application/octet-stream"}
        return Call(
            "POST", "/v1/assets", _model(Asset), params=params, headers=headers, body_file=source
        )

    @staticmethod
    def asset(asset_id: str) -> Call[Asset]:
        return Call("GET", f"/v1/assets/{asset_id}", _model(Asset))

    @staticmethod
    def assets(limit: int, offset: int) -> Call[AssetPage]:
        params = {"limit": limit, "offset": offset}
        return Call("GET", "/v1/assets", _model(AssetPage), params=params)

    @staticmethod
    def delete_asset(asset_id: str) -> Call[None]:
        return Call("DELETE", f"/v1/assets/{asset_id}", lambda response: None)

    @staticmethod
    def limits() -> Call[Limits]:
        return Call("GET", "/v1/limits", _model(Limits))

    @staticmethod
    def usage() -> Call[Usage]:
        return Call("GET", "/v1/usage", _model(Usage))


class EventLines:
    """Server-Sent Events from the lines of a stream, one event per blank line."""

    def __init__(self) -> None:
        self.fields: dict[str, str] = {}

    def feed(self, line: str) -> Event | None:
        if line:
            key, _, value = line.partition(": ")
            self.fields[key] = value
            return None
        fields, self.fields = self.fields, {}
        if not fields:
            return None
        return Event(
            int(fields["id"]), fields.get("event", "message"), json.loads(fields.get("data", "{}"))
        )


def file_chunks(path: Path) -> Iterator[bytes]:
    """A file's bytes, :data:`CHUNK_BYTES` at a time (an upload's body)."""
    with path.open("rb") as file:
        while block := file.read(CHUNK_BYTES):
            yield block


def resume_from(partial: Path) -> dict[str, str]:
    """Headers that resume a download where an earlier try left ``partial``."""
    have = partial.stat().st_size if partial.exists() else 0
    return {"Range": f"bytes={have}-"} if have else {}


def checked(partial: Path, target: Path, sha256: str | None, path: str) -> Path:
    """Check a finished download against its digest, then rename it into place."""
    if sha256 is not None:
        with partial.open("rb") as file:
            got = hashlib.file_digest(file, "sha256").hexdigest()
        if got != sha256:
            partial.unlink()
            raise ArcballError(f"{path}: the download's SHA-256 is {got}, not {sha256}")
    partial.replace(target)
    return target
