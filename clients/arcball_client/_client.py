"""The synchronous client of the arcball-render HTTP service."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, TypeVar

import httpx

from ._calls import (
    FINISHED,
    MAX_WAIT_S,
    PREVIEWS,
    Call,
    EventLines,
    checked,
    connection,
    resume_from,
)
from ._errors import NotFound, ProblemError, TransportError, problem_error, retry_after
from ._models import Asset, AssetPage, Batch, Event, Frame, Job, JobPage, Limits, Usage

__all__ = ["ArcballClient"]

T = TypeVar("T")


class ArcballClient:
    """Submit jobs, follow them and fetch what they made.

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
    """

    def __init__(
        self,
        base_url: str | None = None,
        *,
        token: str | None = None,
        timeout: float = 60.0,
        retries: int = 3,
    ) -> None:
        self.base_url, headers = connection(base_url, token)
        self.retries = retries
        self._http = httpx.Client(base_url=self.base_url, timeout=timeout, headers=headers)

    def __enter__(self) -> ArcballClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    def _send(self, call: Call[T]) -> T:
        """The answer to a call once it succeeds; an ``ArcballError`` otherwise."""
        for attempt in range(self.retries + 1):
            try:
                response = self._http.request(call.method, call.path, **call.arguments())
            except httpx.TransportError as exc:
                raise TransportError(f"cannot reach {self.base_url}: {exc}") from exc
            wait = retry_after(response)
            if response.status_code in (429, 503) and attempt < self.retries and wait <= MAX_WAIT_S:
                time.sleep(wait)
                continue
            if response.status_code >= 400:
                raise problem_error(response)
            return call.read(response)
        raise AssertionError("unreachable")

    def submit_drag(
        self,
        drag: Mapping[str, Any],
        scene: str,
        *,
        idempotency_key: str | None = None,
        **settings: Any,
    ) -> Job:
        """Queue a drag-path job; ``settings`` are ``animation``, ``render``, ``priority``, ``notify``, ``progressive``."""
        return self._send(Call.drag(drag, scene, idempotency_key, settings))

    def submit_turntable(
        self,
        scene: str,
        *,
        turntable: Mapping[str, Any] | None = None,
        idempotency_key: str | None = None,
        **settings: Any,
    ) -> Job:
        """Queue a turntable job."""
        return self._send(Call.turntable(scene, turntable, idempotency_key, settings))

    def submit_orbit(
        self,
        scene: str,
        *,
        orbit: Mapping[str, Any] | None = None,
        idempotency_key: str | None = None,
        **settings: Any,
    ) -> Job:
        """Queue an orbit job: the camera around the still model (``orbit``: pattern, views,
        seed, elevation_deg, roll_deg, ground)."""
        return self._send(Call.orbit(scene, orbit, idempotency_key, settings))

    def submit_batch(
        self, scenes: list[str], *, idempotency_key: str | None = None, **settings: Any
    ) -> Batch:
        """Queue one turntable per scene and render setting (``renders=[...]``)."""
        return self._send(Call.batch(scenes, idempotency_key, settings))

    def job(self, job_id: str) -> Job:
        return self._send(Call.job(job_id))

    def jobs(self, status: str | None = None, limit: int = 50, offset: int = 0) -> JobPage:
        return self._send(Call.jobs(status, limit, offset))

    def batch(self, batch_id: str) -> Batch:
        return self._send(Call.get_batch(batch_id))

    def frames(self, job_id: str) -> list[Frame]:
        return self._send(Call.frames(job_id))

    def cancel(self, job_id: str) -> Job:
        return self._send(Call.action(job_id, "cancel"))

    def retry(self, job_id: str) -> Job:
        return self._send(Call.action(job_id, "retry"))

    def set_priority(self, job_id: str, priority: int) -> Job:
        return self._send(Call.priority(job_id, priority))

    def delete(self, job_id: str) -> None:
        """Delete a finished job and the files only it used."""
        self._send(Call.delete(job_id))

    def upload_asset(
        self,
        path: str | Path,
        *,
        up_axis: str | None = None,
        meters_per_unit: float | None = None,
    ) -> Asset:
        """Upload a model file (USD, USDZ, a zip, glTF, OBJ, STL, PLY); jobs name it by
        ``asset.scene``. ``up_axis`` and ``meters_per_unit`` override the file's own."""
        options = {"up_axis": up_axis, "meters_per_unit": meters_per_unit}
        return self._send(Call.upload(path, options))

    def asset(self, asset_id: str) -> Asset:
        return self._send(Call.asset(asset_id))

    def assets(self, limit: int = 50, offset: int = 0) -> AssetPage:
        return self._send(Call.assets(limit, offset))

    def delete_asset(self, asset_id: str) -> None:
        """Delete an uploaded model (refused while a queued or running job uses it)."""
        self._send(Call.delete_asset(asset_id))

    def limits(self) -> Limits:
        return self._send(Call.limits())

    def usage(self) -> Usage:
        return self._send(Call.usage())

    @contextlib.contextmanager
    def _stream(self, path: str, headers: Mapping[str, str]) -> Iterator[httpx.Response]:
        """A streamed answer whose status is checked first."""
        try:
            with self._http.stream("GET", path, headers=headers, timeout=None) as response:
                if response.status_code >= 400:
                    response.read()
                    raise problem_error(response)
                yield response
        except httpx.TransportError as exc:
            raise TransportError(f"cannot reach {self.base_url}: {exc}") from exc

    def events(self, job_id: str, last_event_id: int | None = None) -> Iterator[Event]:
        """The job's events until it finishes; resumes after ``last_event_id``.

        When the service stops, the stream ends early with a ``shutdown`` event: follow on
        from that event's id once the service is back (as :meth:`follow` does).
        """
        headers = {"Last-Event-ID": str(last_event_id)} if last_event_id is not None else {}
        lines = EventLines()
        with self._stream(f"/v1/jobs/{job_id}/events", headers) as response:
            for line in response.iter_lines():
                if (event := lines.feed(line)) is not None:
                    yield event

    def follow(self, job_id: str, *, patience: float = 120.0) -> Iterator[Event]:
        """The job's events until it finishes, riding out a restart of the service.

        After a ``shutdown`` event or a lost connection, it reconnects with ``Last-Event-ID``
        from the last event it saw, for up to ``patience`` seconds without one.
        """
        last: int | None = None
        deadline = time.monotonic() + patience
        while True:
            try:
                for event in self.events(job_id, last):
                    last, deadline = event.id, time.monotonic() + patience
                    if event.type != "shutdown":
                        yield event
                if self.job(job_id).status in FINISHED:
                    return
            except TransportError:
                if time.monotonic() > deadline:
                    raise
            time.sleep(1.0)

    def wait(self, job_id: str) -> Job:
        """Follow the job until it finishes (through restarts of the service); return it."""
        for _ in self.follow(job_id):
            pass
        return self.job(job_id)

    def fetch(self, path: str, target: Path, sha256: str | None = None) -> Path:
        """Download ``path`` to ``target``: under a temporary name, resumed with ``Range``
        where an earlier try stopped, checked against ``sha256`` when given, then renamed."""
        partial = target.with_name(f".{target.name}.partial")
        headers = resume_from(partial)
        try:
            with (
                self._stream(path, headers) as response,
                partial.open("ab" if response.status_code == 206 else "wb") as out,
            ):
                for block in response.iter_bytes():
                    out.write(block)
        except ProblemError as exc:
            if not (headers and exc.status == 416):  # 416 after a resume: it was all there
                raise
        return checked(partial, target, sha256, path)

    def download(self, job_id: str, folder: str | Path) -> list[Path]:
        """The USD, keyframes, previews and every rendered frame into ``folder``; frames are
        checked against their digests."""
        folder = Path(folder)
        (folder / "frames").mkdir(parents=True, exist_ok=True)
        written = []
        for name in PREVIEWS:
            with contextlib.suppress(NotFound):  # previews of a job that has not succeeded
                written.append(self.fetch(f"/v1/jobs/{job_id}/{name}", folder / name))
        for frame in self.frames(job_id):
            for kind, link in frame.links.items():
                target = folder / "frames" / f"frame.{frame.index:04d}.{kind}"
                written.append(self.fetch(link, target, getattr(frame, kind)))
        return written
