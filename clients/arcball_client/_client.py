"""The synchronous client of the arcball-render HTTP service."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

from ._errors import ArcballError, NotFound, TransportError, problem_error, retry_after

__all__ = ["DEFAULT_SERVER", "FINISHED", "ArcballClient", "Event"]

#: The service ``make run`` starts; ``ARCBALL_SERVER`` overrides it.
DEFAULT_SERVER = "http://127.0.0.1:8000"

#: The longest ``Retry-After`` (seconds) the client waits out by itself on a 429 or 503.
MAX_WAIT_S = 30.0


@dataclass(frozen=True)
class Event:
    """One Server-Sent Event of a job: ``status``, ``activity``, ``progress``, ``frame-error``,
    or ``shutdown`` when the service stops before the job ends."""

    id: int
    type: str
    data: dict[str, Any]


FINISHED = ("succeeded", "failed", "canceled")


class ArcballClient:
    """Submit jobs, follow them and fetch what they made.

    Parameters
    ----------
    base_url : str, optional
        Default: ``ARCBALL_SERVER``, else :data:`DEFAULT_SERVER`.
    token : str, optional
        A bearer token for a service run with ``--auth required``; default: ``ARCBALL_TOKEN``.
    timeout : float
        Seconds to wait for an answer.
    retries : int
        Times a request refused with 429 or 503 is sent again, after its ``Retry-After``
        (when that is at most 30 s).
    """

    def __init__(
        self,
        base_url: str | None = None,
        *,
        token: str | None = None,
        timeout: float = 60.0,
        retries: int = 3,
    ) -> None:
        self.base_url = (base_url or os.environ.get("ARCBALL_SERVER") or DEFAULT_SERVER).rstrip("/")
        token = token or os.environ.get("ARCBALL_TOKEN")
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.retries = retries
        self._http = httpx.Client(base_url=self.base_url, timeout=timeout, headers=headers)

    def __enter__(self) -> ArcballClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    def _call(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        """The response to a request, once it succeeds; an :class:`ArcballError` otherwise."""
        for attempt in range(self.retries + 1):
            try:
                response = self._http.request(method, path, **kwargs)
            except httpx.TransportError as exc:
                raise TransportError(f"cannot reach {self.base_url}: {exc}") from exc
            wait = retry_after(response)
            if response.status_code in (429, 503) and attempt < self.retries and wait <= MAX_WAIT_S:
                time.sleep(wait)
                continue
            if response.status_code >= 400:
                raise problem_error(response)
            return response
        raise AssertionError("unreachable")

    def _submit(
        self, path: str, body: Mapping[str, Any], idempotency_key: str | None
    ) -> dict[str, Any]:
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else {}
        result: dict[str, Any] = self._call("POST", path, json=dict(body), headers=headers).json()
        return result

    def submit_drag(
        self,
        drag: Mapping[str, Any],
        scene: str,
        *,
        idempotency_key: str | None = None,
        **settings: Any,
    ) -> dict[str, Any]:
        """Queue a drag-path job; ``settings`` are ``animation``, ``render``, ``priority``."""
        return self._submit(
            "/v1/jobs", {"drag": dict(drag), "scene": scene, **settings}, idempotency_key
        )

    def submit_turntable(
        self,
        scene: str,
        *,
        turntable: Mapping[str, Any] | None = None,
        idempotency_key: str | None = None,
        **settings: Any,
    ) -> dict[str, Any]:
        """Queue a turntable job."""
        return self._submit(
            "/v1/jobs",
            {"turntable": dict(turntable or {}), "scene": scene, **settings},
            idempotency_key,
        )

    def submit_batch(
        self, scenes: list[str], *, idempotency_key: str | None = None, **settings: Any
    ) -> dict[str, Any]:
        """Queue one turntable per scene and render setting (``renders=[...]``)."""
        return self._submit("/v1/batches", {"scenes": scenes, **settings}, idempotency_key)

    def job(self, job_id: str) -> dict[str, Any]:
        result: dict[str, Any] = self._call("GET", f"/v1/jobs/{job_id}").json()
        return result

    def jobs(self, status: str | None = None, limit: int = 50, offset: int = 0) -> dict[str, Any]:
        params: dict[str, Any] = {
            "limit": limit,
            "offset": offset,
            **({"status": status} if status else {}),
        }
        result: dict[str, Any] = self._call("GET", "/v1/jobs", params=params).json()
        return result

    def cancel(self, job_id: str) -> dict[str, Any]:
        result: dict[str, Any] = self._call("POST", f"/v1/jobs/{job_id}/cancel").json()
        return result

    def retry(self, job_id: str) -> dict[str, Any]:
        result: dict[str, Any] = self._call("POST", f"/v1/jobs/{job_id}/retry").json()
        return result

    def delete(self, job_id: str) -> None:
        """Delete a finished job and the files only it used."""
        self._call("DELETE", f"/v1/jobs/{job_id}")

    def events(self, job_id: str, last_event_id: int | None = None) -> Iterator[Event]:
        """The job's events until it finishes; resumes after ``last_event_id``.

        When the service stops, the stream ends early with a ``shutdown`` event: follow on
        from that event's id once the service is back.
        """
        headers = {"Last-Event-ID": str(last_event_id)} if last_event_id is not None else {}
        with self._stream(f"/v1/jobs/{job_id}/events", headers) as response:
            fields: dict[str, str] = {}
            for line in response.iter_lines():
                if line:
                    key, _, value = line.partition(": ")
                    fields[key] = value
                    continue
                if fields:
                    yield Event(
                        int(fields["id"]),
                        fields.get("event", "message"),
                        json.loads(fields.get("data", "{}")),
                    )
                fields = {}

    def follow(self, job_id: str, *, patience: float = 120.0) -> Iterator[Event]:
        """The job's events until it finishes, riding out a restart of the service.

        After a ``shutdown`` event or a lost connection, it reconnects from the last event
        it saw, for up to ``patience`` seconds without one.
        """
        last: int | None = None
        deadline = time.monotonic() + patience
        while True:
            try:
                for event in self.events(job_id, last):
                    last, deadline = event.id, time.monotonic() + patience
                    if event.type != "shutdown":
                        yield event
                if self.job(job_id)["status"] in FINISHED:
                    return
            except (TransportError, httpx.TransportError):
                if time.monotonic() > deadline:
                    raise
            time.sleep(1.0)

    def wait(self, job_id: str) -> dict[str, Any]:
        """Follow the job until it finishes (through restarts of the service); return it."""
        for _ in self.follow(job_id):
            pass
        return self.job(job_id)

    @contextlib.contextmanager
    def _stream(
        self, path: str, headers: Mapping[str, str] | None = None
    ) -> Iterator[httpx.Response]:
        """A streamed answer whose status is checked first."""
        try:
            with self._http.stream("GET", path, headers=headers, timeout=None) as response:
                if response.status_code >= 400:
                    response.read()
                    raise problem_error(response)
                yield response
        except httpx.TransportError as exc:
            raise TransportError(f"cannot reach {self.base_url}: {exc}") from exc

    def fetch(self, path: str, target: Path, sha256: str | None = None) -> Path:
        """Download ``path`` to ``target``: under a temporary name, resumed with ``Range``
        where an earlier try stopped, checked against ``sha256`` when given, then renamed."""
        partial = target.with_name(f".{target.name}.partial")
        have = partial.stat().st_size if partial.exists() else 0
        headers = {"Range": f"bytes={have}-"} if have else {}
        try:
            with (
                self._stream(path, headers) as response,
                partial.open("ab" if response.status_code == 206 else "wb") as out,
            ):
                for block in response.iter_bytes():
                    out.write(block)
        except ArcballError as exc:
            if have and getattr(exc, "status", None) == 416:  # it was all there already
                pass
            else:
                raise
        if sha256 is not None:
            with partial.open("rb") as file:
                got = hashlib.file_digest(file, "sha256").hexdigest()
            if got != sha256:
                partial.unlink()
                raise ArcballError(f"{path}: the download's SHA-256 is {got}, not {sha256}")
        partial.replace(target)
        return target

    def download(self, job_id: str, folder: str | Path) -> list[Path]:
        """The USD, keyframes, previews and every rendered frame into ``folder``; frames are
        checked against their digests."""
        folder = Path(folder)
        (folder / "frames").mkdir(parents=True, exist_ok=True)
        written = []
        for name in ("animation.usda", "keyframes.json", "contact-sheet.png", "preview.gif"):
            try:
                written.append(self.fetch(f"/v1/jobs/{job_id}/{name}", folder / name))
            except NotFound:  # previews of a job that has not succeeded
                continue
        for frame in self._call("GET", f"/v1/jobs/{job_id}/frames").json():
            for kind, link in frame.get("links", {}).items():
                target = folder / "frames" / f"frame.{frame['index']:04d}.{kind}"
                written.append(self.fetch(link, target, frame.get(kind)))
        return written
