"""What can go wrong talking to the service, as one tree of exceptions."""

from __future__ import annotations

from typing import Any

import httpx

__all__ = [
    "ArcballError",
    "Conflict",
    "LimitExceeded",
    "NotFound",
    "ProblemError",
    "RateLimited",
    "TransportError",
    "Unauthorized",
    "problem_error",
]


class ArcballError(Exception):
    """Anything this client raises."""


class TransportError(ArcballError):
    """The service could not be reached, or stopped answering (httpx's error is the cause)."""


class ProblemError(ArcballError):
    """The service answered with an error (an RFC 9457 problem document).

    Attributes
    ----------
    status : int
    title, type, detail : str
    errors : list of dict
        ``{"path", "message"}`` for each bad field, when the service named several.
    """

    def __init__(self, status: int, document: dict[str, Any]) -> None:
        self.status = status
        self.title = str(document.get("title", ""))
        self.type = str(document.get("type", "about:blank"))
        self.detail = str(document.get("detail", ""))
        self.errors: list[dict[str, str]] = list(document.get("errors") or [])
        super().__init__(f"{status}: {self.detail}")


class Unauthorized(ProblemError):
    """401: no token, or one unknown or revoked."""


class NotFound(ProblemError):
    """404: no such job, batch, scene or frame (or another owner's)."""


class Conflict(ProblemError):
    """409: not in a state that allows this."""


class LimitExceeded(ProblemError):
    """413 or 507: a body over the limit, or a full store."""


class RateLimited(ProblemError):
    """429: over a quota or the request rate; ``retry_after`` is in seconds."""

    def __init__(self, status: int, document: dict[str, Any], retry_after: float) -> None:
        super().__init__(status, document)
        self.retry_after = retry_after


_BY_STATUS: dict[int, type[ProblemError]] = {
    401: Unauthorized,
    404: NotFound,
    409: Conflict,
    413: LimitExceeded,
    507: LimitExceeded,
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
    if response.status_code == 429:
        return RateLimited(429, document, retry_after(response))
    kind = _BY_STATUS.get(response.status_code, ProblemError)
    return kind(response.status_code, document)
