"""The asynchronous client of the arcball-render HTTP service.

This file is the one source of both clients: ``_client.py`` (``ArcballClient``) is made from
it by ``_build/make_sync.py`` (``await`` and ``async`` dropped, ``Async`` names made plain,
:mod:`._async_io` swapped for :mod:`._sync_io`), when the package is built and by ``make``.
Edit this file, never the other.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import AsyncIterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import httpx

from ._async_io import iterate, offload, sleep
from ._calls import (
    FINISHED,
    MAX_WAIT_S,
    PREVIEWS,
    Call,
    EventLines,
    checked,
    connection,
    file_chunks,
    resume_from,
)
from ._errors import (
    NotFoundError,
    ProblemError,
    TransportError,
    problem_error,
    retry_after,
    transport_error,
)
from ._models import Asset, AssetPage, Batch, Event, Frame, Job, JobPage, Limits, Usage
from ._types import (
    Action,
    BatchSettings,
    JobSettings,
    OrbitSpec,
    TurntableSpec,
    ViewsSpec,
)

if TYPE_CHECKING:  # annotations only: the package needs no more than httpx and pydantic
    from typing_extensions import Unpack

__all__ = ["AsyncArcballClient"]

T = TypeVar("T")


class AsyncArcballClient:
    """Submit jobs, follow them and fetch what they made, from asyncio code.

    Every method is a coroutine (``events`` and ``follow`` are async iterators), and every
    file it reads or writes is read or written in a worker thread: the event loop never
    waits on a disk.

    Parameters
    ----------
    base_url : str, optional
        Default: ``ARCBALL_SERVER``, else ``http://127.0.0.1:8000``.
    token : str, optional
        A bearer token for a service run with ``--auth required``; default: ``ARCBALL_TOKEN``.
    timeout : float
        Seconds to wait for an answer.
    retries : int
        Times a request refused with 429 or 503 is sent again after its ``Retry-After``
        (when that is at most 30 s).
    transport : httpx.AsyncBaseTransport, optional
        What carries the requests: ``httpx.ASGITransport(app)`` talks to the service in the
        same process, ``httpx.MockTransport(handler)`` to a function.
    http_client : httpx.AsyncClient, optional
        A client of your own (proxies, certificates, event hooks); it stays yours to close.
    """

    def __init__(
        self,
        base_url: str | None = None,
        *,
        token: str | None = None,
        timeout: float = 60.0,
        retries: int = 3,
        transport: httpx.AsyncBaseTransport | None = None,
        http_client: httpx.AsyncClient | None = None,
    ) -> None:
        self.base_url, self._headers = connection(base_url, token)
        self.retries = retries
        self._owned = http_client is None
        self._http = http_client or httpx.AsyncClient(timeout=timeout, transport=transport)

    async def __aenter__(self) -> AsyncArcballClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        """Close the connections (not those of an ``http_client`` given)."""
        if self._owned:
            await self._http.aclose()

    def _url(self, path: str) -> str:
        return path if path.startswith(("http://", "https://")) else self.base_url + path

    async def _request(self, call: Call[Any]) -> httpx.Response:
        arguments = call.arguments()
        arguments["headers"] = {**self._headers, **arguments["headers"]}
        if call.body_file is not None:  # streamed from disk, its length told first
            size = await offload(os.path.getsize, call.body_file)
            arguments["headers"]["Content-Length"] = str(size)
            arguments["content"] = iterate(file_chunks(call.body_file))
        try:
            return await self._http.request(call.method, self._url(call.path), **arguments)
        except httpx.TransportError as exc:
            raise transport_error(exc, self.base_url) from exc

    async def _send(self, call: Call[T]) -> T:
        """The answer to a call once it succeeds; an ``ArcballError`` otherwise."""
        for attempt in range(self.retries + 1):
            response = await self._request(call)
            wait = retry_after(response)
            if response.status_code in (429, 503) and attempt < self.retries and wait <= MAX_WAIT_S:
                await sleep(wait)
                continue
            if response.status_code >= 400:
                raise problem_error(response)
            return call.read(response)
        raise AssertionError("unreachable")

    async def submit_drag(
        self,
        drag: Mapping[str, Any],
        scene: str,
        *,
        idempotency_key: str | None = None,
        **settings: Unpack[JobSettings],
    ) -> Job:
        """Queue a drag-path job (``drag``: the recorded path, ``docs/conventions.md``) on a
        shipped scene or ``asset:ID``; ``settings`` as :class:`JobSettings` types them."""
        return await self._send(Call.drag(drag, scene, idempotency_key, settings))

    async def submit_turntable(
        self,
        scene: str,
        *,
        turntable: TurntableSpec | None = None,
        idempotency_key: str | None = None,
        **settings: Unpack[JobSettings],
    ) -> Job:
        """Queue a turntable job: ``turntable`` frames, axis and degrees."""
        return await self._send(Call.turntable(scene, turntable, idempotency_key, settings))

    async def submit_orbit(
        self,
        scene: str,
        *,
        orbit: OrbitSpec | None = None,
        idempotency_key: str | None = None,
        **settings: Unpack[JobSettings],
    ) -> Job:
        """Queue an orbit job: the camera around the still model (``orbit``: pattern, views,
        seed, elevation_deg, roll_deg, ground)."""
        return await self._send(Call.orbit(scene, orbit, idempotency_key, settings))

    async def submit_views(
        self,
        scene: str,
        views: ViewsSpec,
        *,
        idempotency_key: str | None = None,
        **settings: Unpack[JobSettings],
    ) -> Job:
        """Queue exactly the given cameras, one a frame (``views``: a ``nerfstudio``
        transforms.json, a ``colmap`` model or ``matrices``); the frames take their size."""
        return await self._send(Call.views(scene, views, idempotency_key, settings))

    async def submit_batch(
        self,
        scenes: list[str],
        *,
        idempotency_key: str | None = None,
        **settings: Unpack[BatchSettings],
    ) -> Batch:
        """Queue one turntable (or orbit) per scene and render setting (``renders=[...]``)."""
        return await self._send(Call.batch(scenes, idempotency_key, settings))

    async def job(self, job_id: str) -> Job:
        """One job and its progress."""
        return await self._send(Call.job(job_id))

    async def jobs(self, status: str | None = None, limit: int = 50, offset: int = 0) -> JobPage:
        """A page of jobs (the caller's; an admin's: everyone's), newest first."""
        return await self._send(Call.jobs(status, limit, offset))

    async def batch(self, batch_id: str) -> Batch:
        """A batch and its jobs."""
        return await self._send(Call.get_batch(batch_id))

    async def frames(self, job_id: str) -> list[Frame]:
        """Every frame of a job, with the digests and links of those rendered."""
        return await self._send(Call.frames(job_id))

    async def cancel(self, job_id: str) -> Job:
        """Cancel a job: at once when queued, after the chunks in flight when running."""
        return await self._send(Call.action(job_id, Action.cancel))

    async def retry(self, job_id: str) -> Job:
        """Queue a failed or canceled job again; its rendered frames are kept."""
        return await self._send(Call.action(job_id, Action.retry))

    async def set_priority(self, job_id: str, priority: int) -> Job:
        """Change an unfinished job's priority (0 … 100, higher first)."""
        return await self._send(Call.priority(job_id, priority))

    async def delete(self, job_id: str) -> None:
        """Delete a finished job and the files only it used."""
        await self._send(Call.delete(job_id))

    async def upload_asset(
        self,
        path: str | Path,
        *,
        up_axis: str | None = None,
        meters_per_unit: float | None = None,
    ) -> Asset:
        """Upload a model file (USD, USDZ, a zip, glTF, OBJ, STL, PLY), streamed from disk;
        jobs name it by ``asset.scene``. ``up_axis`` and ``meters_per_unit`` override the
        file's own."""
        options = {"up_axis": up_axis, "meters_per_unit": meters_per_unit}
        return await self._send(Call.upload(path, options))

    async def asset(self, asset_id: str) -> Asset:
        """One uploaded model."""
        return await self._send(Call.asset(asset_id))

    async def assets(self, limit: int = 50, offset: int = 0) -> AssetPage:
        """A page of uploaded models, newest first."""
        return await self._send(Call.assets(limit, offset))

    async def delete_asset(self, asset_id: str) -> None:
        """Delete an uploaded model (refused while a queued or running job uses it)."""
        await self._send(Call.delete_asset(asset_id))

    async def limits(self) -> Limits:
        """The limits the service holds every request to."""
        return await self._send(Call.limits())

    async def usage(self) -> Usage:
        """The caller's jobs, frames and bytes against their quotas."""
        return await self._send(Call.usage())

    @contextlib.asynccontextmanager
    async def _stream(self, path: str, headers: Mapping[str, str]) -> AsyncIterator[httpx.Response]:
        """A streamed answer whose status is checked first."""
        request = self._http.build_request(
            "GET", self._url(path), headers={**self._headers, **headers}, timeout=None
        )
        try:
            response = await self._http.send(request, stream=True)
        except httpx.TransportError as exc:
            raise transport_error(exc, self.base_url) from exc
        try:
            if response.status_code >= 400:
                await response.aread()
                raise problem_error(response)
            yield response
        except httpx.TransportError as exc:
            raise transport_error(exc, self.base_url) from exc
        finally:
            await response.aclose()

    async def events(self, job_id: str, last_event_id: int | None = None) -> AsyncIterator[Event]:
        """The job's events until it finishes; resumes after ``last_event_id``.

        When the service stops, the stream ends early with a ``shutdown`` event: follow on
        from that event's id once the service is back (as :meth:`follow` does).
        """
        headers = {"Last-Event-ID": str(last_event_id)} if last_event_id is not None else {}
        lines = EventLines()
        async with self._stream(f"/v1/jobs/{job_id}/events", headers) as response:
            async for line in response.aiter_lines():
                if (event := lines.feed(line)) is not None:
                    yield event

    async def follow(self, job_id: str, *, patience: float = 120.0) -> AsyncIterator[Event]:
        """The job's events until it finishes, riding out a restart of the service.

        After a ``shutdown`` event or a lost connection, it reconnects with ``Last-Event-ID``
        from the last event it saw, for up to ``patience`` seconds without one.
        """
        last: int | None = None
        deadline = time.monotonic() + patience
        while True:
            try:
                async for event in self.events(job_id, last):
                    last, deadline = event.id, time.monotonic() + patience
                    if event.type != "shutdown":
                        yield event
                if (await self.job(job_id)).status in FINISHED:
                    return
            except TransportError:
                if time.monotonic() > deadline:
                    raise
            await sleep(1.0)

    async def wait(self, job_id: str) -> Job:
        """Follow the job until it finishes (through restarts of the service); return it."""
        async for _ in self.follow(job_id):
            pass
        return await self.job(job_id)

    async def fetch(self, path: str, target: Path, sha256: str | None = None) -> Path:
        """Download ``path`` to ``target``: under a temporary name, resumed with ``Range``
        where an earlier try stopped, checked against ``sha256`` when given, then renamed."""
        partial = target.with_name(f".{target.name}.partial")
        headers = await offload(resume_from, partial)
        try:
            async with self._stream(path, headers) as response:
                mode = "ab" if response.status_code == 206 else "wb"
                out = await offload(partial.open, mode)
                try:
                    async for block in response.aiter_bytes():
                        await offload(out.write, block)
                finally:
                    await offload(out.close)
        except ProblemError as exc:
            if not (headers and exc.status == 416):  # 416 after a resume: it was all there
                raise
        return await offload(checked, partial, target, sha256, path)

    async def download(self, job_id: str, folder: str | Path) -> list[Path]:
        """The USD, keyframes, previews and every rendered frame into ``folder``; frames are
        checked against their digests."""
        folder = Path(folder)
        await offload((folder / "frames").mkdir, parents=True, exist_ok=True)
        written = []
        for name in PREVIEWS:
            with contextlib.suppress(NotFoundError):  # previews of a job that has not succeeded
                written.append(await self.fetch(f"/v1/jobs/{job_id}/{name}", folder / name))
        for frame in await self.frames(job_id):
            for kind, link in frame.links.items():
                target = folder / "frames" / f"frame.{frame.index:04d}.{kind}"
                written.append(await self.fetch(link, target, getattr(frame, kind)))
        return written
