"""HEAD answered wherever GET is: the same status and headers, no body (RFC 9110 §9.3.2).

The route runs as for a GET; once it has sent its status and headers, the answer ends, and
whatever body it would have streamed is never read.
"""

from __future__ import annotations

from starlette.types import ASGIApp, Message, Receive, Scope, Send

__all__ = ["HeadAsGet"]


class _Sent(Exception):  # noqa: N818 (a signal, not an error)
    """The headers of a HEAD answer have gone: stop the route."""


def _is_sent(exc: BaseException) -> bool:
    if isinstance(exc, _Sent):
        return True
    inner: tuple[BaseException, ...] = getattr(exc, "exceptions", ())
    return bool(inner) and all(_is_sent(e) for e in inner)


class HeadAsGet:
    """Middleware: a HEAD request runs its GET route, and only the head of the answer is sent."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "HEAD":
            await self.app(scope, receive, send)
            return

        async def head_only(message: Message) -> None:
            if message["type"] == "http.response.start":
                await send(message)
                await send({"type": "http.response.body", "body": b"", "more_body": False})
                raise _Sent

        try:
            await self.app({**scope, "method": "GET"}, receive, head_only)
        except BaseException as exc:
            if not _is_sent(exc):
                raise
