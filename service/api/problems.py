"""RFC 9457 problem details for every error, and guards that refuse requests before the app: a
body limit that chunking cannot dodge, and the hosts answered."""

from __future__ import annotations

import json
from collections.abc import Sequence
from http import HTTPStatus
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from ..accounts import QuotaError
from ..database import DatabaseUnavailableError
from ..jobs.admission import AdmissionError, CapacityError

__all__ = [
    "PROBLEM_JSON",
    "AllowedHosts",
    "BodyLimit",
    "Problem",
    "ProblemDocument",
    "install_problem_handlers",
    "problem_response",
    "problems",
]

PROBLEM_JSON = "application/problem+json"


class FieldProblem(BaseModel):
    path: str = Field(
        description="Where, in the words of the request: drag.strokes[0].samples[3][0]."
    )
    message: str


class ProblemDocument(BaseModel):
    """RFC 9457 problem details, the body of every error this service answers."""

    type: str = "about:blank"
    title: str
    status: int
    detail: str = Field(description="What is wrong, in a sentence that names the field.")
    instance: str = Field(description="The path that was asked for.")
    errors: list[FieldProblem] | None = Field(
        None, description="Each bad value, when there are several."
    )


_MEANINGS = {
    400: "The request is malformed (a Range header, for instance).",
    401: "No token, or one unknown or revoked (with --auth required); see WWW-Authenticate.",
    403: "The token may not do this: it is not an admin's.",
    404: "No such job, batch, scene, asset or frame.",
    409: "The job is not in a state that allows this (or the asset is in use).",
    413: "The request body is larger than max_body_bytes (an upload: max_upload_bytes), or "
    "an upload unpacks past a limit.",
    415: "An upload in a format this service does not read.",
    416: "The Range is outside the file.",
    422: "A value is invalid or over a limit; errors name each field.",
    429: "Over a quota or the request rate of the caller; see Retry-After.",
    503: "The queue is full, the service is stopping, the job database does not answer (no "
    "change was made), or (/readyz) a dependency it needs does not answer; see Retry-After.",
    507: "The store is at max_store_bytes; delete finished jobs or assets.",
}


def problems(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for these error statuses, each ``application/problem+json``."""
    schema = {"$ref": "#/components/schemas/ProblemDocument"}
    return {
        status: {"description": _MEANINGS[status], "content": {PROBLEM_JSON: {"schema": schema}}}
        for status in statuses
    }


class Problem(Exception):  # noqa: N818 (an answer, not only an error)
    """An error the API answers with: status, a short title, and what exactly is wrong."""

    def __init__(
        self,
        status: int,
        detail: str,
        *,
        errors: list[dict[str, str]] | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(detail)
        self.status = status
        self.detail = detail
        self.errors = errors
        self.headers = headers


def problem_response(
    status: int,
    detail: str,
    instance: str,
    errors: list[dict[str, str]] | None = None,
    headers: dict[str, str] | None = None,
) -> JSONResponse:
    body: dict[str, Any] = {
        "type": "about:blank",
        "title": HTTPStatus(status).phrase,
        "status": status,
        "detail": detail,
        "instance": instance,
    }
    if errors:
        body["errors"] = errors
    return JSONResponse(body, status_code=status, media_type=PROBLEM_JSON, headers=headers)


def _field_path(loc: tuple[Any, ...]) -> str:
    parts = [p for p in loc if p != "body"]
    path = ""
    for part in parts:
        path += f"[{part}]" if isinstance(part, int) else (f".{part}" if path else str(part))
    return path or "body"


def _unreadable_body(request: Request, cause: BaseException) -> JSONResponse:
    if isinstance(cause, RecursionError):
        message = "JSON nested too deeply to read"
    elif isinstance(cause, UnicodeDecodeError):
        message = f"not UTF-8 (byte {cause.start}: {cause.reason})"
    else:
        message = f"cannot be read as JSON ({cause.__class__.__name__})"
    return problem_response(
        400, f"body: {message}", request.url.path, [{"path": "body", "message": message}]
    )


def install_problem_handlers(app: FastAPI) -> None:
    """Every error as ``application/problem+json``; validation errors name each field."""

    @app.exception_handler(Problem)
    async def _problem(request: Request, exc: Problem) -> JSONResponse:
        return problem_response(exc.status, exc.detail, request.url.path, exc.errors, exc.headers)

    @app.exception_handler(AdmissionError)
    async def _refused(request: Request, exc: AdmissionError) -> JSONResponse:
        errors = [{"path": p or "body", "message": m} for p, m in exc.problems]
        return problem_response(422, str(exc), request.url.path, errors)

    @app.exception_handler(QuotaError)
    async def _quota(request: Request, exc: QuotaError) -> JSONResponse:
        if exc.retry_after is None:  # no wait makes it fit: a request over the whole quota
            return problem_response(422, str(exc), request.url.path)
        headers = {"Retry-After": str(exc.retry_after)}
        return problem_response(429, str(exc), request.url.path, headers=headers)

    @app.exception_handler(DatabaseUnavailableError)
    async def _no_database(request: Request, exc: DatabaseUnavailableError) -> JSONResponse:
        headers = {"Retry-After": "5"}
        return problem_response(503, f"{exc}: try again", request.url.path, headers=headers)

    @app.exception_handler(CapacityError)
    async def _full(request: Request, exc: CapacityError) -> JSONResponse:
        headers = {"Retry-After": "30"} if exc.status == 503 else None
        return problem_response(exc.status, str(exc), request.url.path, headers=headers)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = []
        for error in exc.errors():
            message = str(error.get("msg", "invalid")).removeprefix("Value error, ")
            path = _field_path(tuple(error.get("loc", ())))
            if error.get("type") == "json_invalid":
                # FastAPI's decoder gives the character; pydantic's, line and column.
                loc = tuple(error.get("loc", ()))
                where = f" at character {loc[1]}" if len(loc) > 1 else ""
                reason = error.get("ctx", {}).get("error", message)
                path, message = "body", f"malformed JSON{where}: {reason}"
            errors.append({"path": path, "message": message})
        detail = "; ".join(f"{e['path']}: {e['message']}" for e in errors[:3])
        return problem_response(422, detail, request.url.path, errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        if exc.status_code == 400 and exc.__cause__ is not None:  # FastAPI could not read the body
            return _unreadable_body(request, exc.__cause__)
        detail = exc.detail if isinstance(exc.detail, str) else json.dumps(exc.detail)
        return problem_response(
            exc.status_code, detail, request.url.path, headers=getattr(exc, "headers", None)
        )

    @app.exception_handler(Exception)
    async def _unexpected(
        request: Request, exc: Exception
    ) -> JSONResponse:  # never a bare 500 page
        return problem_response(500, f"internal error: {exc.__class__.__name__}", request.url.path)


class BodyLimit:
    """Refuse request bodies over ``max_bytes`` with 413: by ``Content-Length`` at once, and by
    counting what arrives (chunked bodies declare no length), before the app sees any of it.

    The routes in ``streamed`` (path → method) read their own bodies as they arrive, to a
    file and under their own limit (uploads), so they pass through unbuffered.
    """

    def __init__(
        self, app: ASGIApp, max_bytes: int, streamed: dict[str, str] | None = None
    ) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.streamed = streamed or {}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or (
            self.streamed.get(scope.get("path", "")) == scope.get("method")
        ):
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers", [])).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_bytes:
            await self._refuse(scope, receive, send)
            return
        chunks: list[bytes] = []
        size, more = 0, True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                return  # the client went away
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            more = message.get("more_body", False)
            if size > self.max_bytes:
                await self._refuse(scope, receive, send)
                return
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": b"".join(chunks), "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _refuse(self, scope: Scope, receive: Receive, send: Send) -> None:
        response = problem_response(
            413, f"the request body is larger than {self.max_bytes} bytes", scope.get("path", "")
        )
        await response(scope, receive, send)


class AllowedHosts:
    """Refuse requests whose ``Host`` is not one of ``hosts`` (ports ignored) with 400: a
    guard against DNS rebinding when the service answers on a public address."""

    def __init__(self, app: ASGIApp, hosts: Sequence[str]) -> None:
        self.app = app
        self.hosts = {h.lower() for h in hosts}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and self.hosts:
            host = dict(scope.get("headers", [])).get(b"host", b"").decode("latin-1")
            name = host.rsplit(":", 1)[0] if not host.endswith("]") else host
            if name.lower() not in self.hosts:
                allowed = ", ".join(sorted(self.hosts))
                response = problem_response(
                    400, f"Host: {host!r} is not one this service answers to ({allowed})",
                    scope.get("path", ""),
                )  # fmt: skip
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)
