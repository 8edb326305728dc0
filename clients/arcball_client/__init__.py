"""A Python client for the arcball-render HTTP service: it speaks HTTP only (httpx).

>>> from arcball_client import ArcballClient
>>> with ArcballClient("http://127.0.0.1:8000") as client:           # doctest: +SKIP
...     job = client.submit_drag(drag, scene="gnomon", render={"width": 256, "height": 256})
...     for event in client.events(job["id"]):
...         print(event.type, event.data)
...     client.download(job["id"], "out/")
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

__all__ = ["ArcballClient", "Event", "ServiceError"]


class ServiceError(RuntimeError):
    """A problem (RFC 9457) the service answered with."""

    def __init__(
        self, status: int, detail: str, errors: list[dict[str, str]] | None = None
    ) -> None:
        super().__init__(f"{status}: {detail}")
        self.status = status
        self.detail = detail
        self.errors = errors or []


@dataclass(frozen=True)
class Event:
    """One Server-Sent Event of a job: ``status``, ``activity``, ``progress``, ``frame-error``,
    or ``shutdown`` when the service stops before the job ends."""

    id: int
    type: str
    data: dict[str, Any]


FINISHED = ("succeeded", "failed", "canceled")


class ArcballClient:
    """Submit jobs, follow them and fetch what they made."""

    def __init__(self, base_url: str, *, timeout: float = 60.0) -> None:
        self._http = httpx.Client(base_url=base_url.rstrip("/"), timeout=timeout)

    def __enter__(self) -> ArcballClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    def _call(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        response = self._http.request(method, path, **kwargs)
        if response.status_code >= 400:
            try:
                problem = response.json()
            except ValueError:
                problem = {"detail": response.text}
            raise ServiceError(
                response.status_code, str(problem.get("detail", "")), problem.get("errors")
            )
        return response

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
        with self._http.stream(
            "GET", f"/v1/jobs/{job_id}/events", headers=headers, timeout=None
        ) as response:
            if response.status_code >= 400:
                response.read()
                raise ServiceError(response.status_code, response.json().get("detail", ""))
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
            except httpx.TransportError:
                if time.monotonic() > deadline:
                    raise
            time.sleep(1.0)

    def wait(self, job_id: str) -> dict[str, Any]:
        """Follow the job until it finishes (through restarts of the service); return it."""
        for _ in self.follow(job_id):
            pass
        return self.job(job_id)

    def download(self, job_id: str, folder: str | Path) -> list[Path]:
        """The USD, keyframes, previews and every rendered frame into ``folder``."""
        folder = Path(folder)
        (folder / "frames").mkdir(parents=True, exist_ok=True)
        written = []
        for name in ("animation.usda", "keyframes.json", "contact-sheet.png", "preview.gif"):
            response = self._http.get(f"/v1/jobs/{job_id}/{name}")
            if response.status_code == 200:
                (folder / name).write_bytes(response.content)
                written.append(folder / name)
        for frame in self._call("GET", f"/v1/jobs/{job_id}/frames").json():
            for kind, link in frame.get("links", {}).items():
                target = folder / "frames" / f"frame.{frame['index']:04d}.{kind}"
                with self._http.stream("GET", link) as response, target.open("wb") as out:
                    for block in response.iter_bytes():
                        out.write(block)
                written.append(target)
        return written
