"""What can go wrong talking to the service, as one tree of exceptions.

::

    ArcballError
    ├── TransportError            the service could not be reached
    │   └── TimeoutError          it did not answer in time (also a builtin TimeoutError)
    └── ProblemError              it answered with an error (an RFC 9457 problem document)
        ├── ValidationError       400, 422: ``errors`` names each bad field
        ├── AuthenticationError   401
        ├── PermissionError       403 (also a builtin PermissionError)
        ├── NotFoundError         404
        ├── ConflictError         409
        ├── LimitExceededError    413, 507
        ├── RateLimitError        429: ``retry_after``
        └── ServerError           5xx

Each keeps the ``request`` it answers (and a ``ProblemError`` its ``response``), as
``httpx.HTTPStatusError`` does.
"""

from __future__ import annotations

import builtins
from typing import Any

import httpx

__all__ = [
    "ArcballError",
    "AuthenticationError",
    "ConflictError",
    "LimitExceededError",
    "NotFoundError",
    "PermissionError",
    "ProblemError",
    "RateLimitError",
    "ServerError",
    "TimeoutError",
    "TransportError",
    "ValidationError",
    "problem_error",
    "retry_after",
    "transport_error",
]


class ArcballError(Exception):
    """Anything this client raises."""


class TransportError(ArcballError):
    """The service could not be reached, or stopped answering (httpx's error is the cause)."""

    def __init__(self, message: str, request: httpx.Request | None = None) -> None:
        super().__init__(message)
        self.request = request


class TimeoutError(TransportError, builtins.TimeoutError):
    """The service took longer than the client's ``timeout`` to connect, answer or send."""


class ProblemError(ArcballError):
    """The service answered with an error (an RFC 9457 problem document).

    Attributes
    ----------
    status : int
    title, type, detail : str
    errors : list of dict
        ``{"path", "message"}`` for each bad field, when the service named several.
    request : httpx.Request
    response : httpx.Response
    """

    def __init__(self, response: httpx.Response, document: dict[str, Any]) -> None:
        self.response = response
        self.request = response.request
        self.status = response.status_code
        self.title = str(document.get("title", ""))
        self.type = str(document.get("type", "about:blank"))
        self.detail = str(document.get("detail", ""))
        self.errors: list[dict[str, str]] = list(document.get("errors") or [])
        super().__init__(f"{self.status}: {self.detail}")


class ValidationError(ProblemError):
    """400 or 422: the request is malformed, or a field is out of range (see ``errors``)."""


class AuthenticationError(ProblemError):
    """401: no token, or one unknown or revoked."""


class PermissionError(ProblemError, builtins.PermissionError):
    """403: the token may not do this (an admin's route, another owner's job)."""


class NotFoundError(ProblemError):
    """404: no such job, batch, scene, asset or frame (or another owner's)."""


class ConflictError(ProblemError):
    """409: not in a state that allows this (a finished job's priority, say)."""


class LimitExceededError(ProblemError):
    """413 or 507: a body over the limit, or a full store."""


class RateLimitError(ProblemError):
    """429: over a quota or the request rate; ``retry_after`` is in seconds."""

    def __init__(self, response: httpx.Response, document: dict[str, Any]) -> None:
        super().__init__(response, document)
        self.retry_after = retry_after(response)


class ServerError(ProblemError):
    """5xx: the service failed, or is unavailable for now (503 carries ``Retry-After``)."""


_BY_STATUS: dict[int, type[ProblemError]] = {
    400: ValidationError,
    401: AuthenticationError,
    403: PermissionError,
    404: NotFoundError,
    409: ConflictError,
    413: LimitExceededError,
    422: ValidationError,
    429: RateLimitError,
    507: LimitExceededError,
}


def retry_after(response: httpx.Response) -> float:
    """Seconds the service asked to wait (``Retry-After``), 1 when it did not say."""
    try:
        return max(0.0, float(response.headers.get("retry-after", "1")))
    except ValueError:
        return 1.0


def problem_error(response: httpx.Response) -> ProblemError:
    """The exception for an error response (its body read)."""
    try:
        document = response.json()
        if not isinstance(document, dict):
            raise ValueError
    except ValueError:
        document = {"detail": response.text.strip() or response.reason_phrase}
    default = ServerError if response.status_code >= 500 else ProblemError
    return _BY_STATUS.get(response.status_code, default)(response, document)


def transport_error(exc: httpx.TransportError, base_url: str) -> TransportError:
    """Ours for httpx's: a :class:`TimeoutError` for a timeout."""
    try:
        request: httpx.Request | None = exc.request
    except RuntimeError:  # raised before a request was made
        request = None
    kind = TimeoutError if isinstance(exc, httpx.TimeoutException) else TransportError
    return kind(f"cannot reach {base_url}: {exc}", request)
