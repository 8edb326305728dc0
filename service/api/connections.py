"""Bounds at the socket: what a connection may cost before the app sees a request.

uvicorn's parser takes headers of any size, waits for a slow client forever and accepts
connections until the process runs out of descriptors. :func:`bounded_http` is its
httptools protocol with those bounds added, each answered in the protocol's own terms:

- headers past ``max_header_bytes`` get 431 and the connection is closed;
- a connection that has not finished its headers within ``header_seconds`` of its first
  byte (or of opening, for one that sends nothing) is answered 408 and closed;
- a request body that goes ``body_stall_seconds`` without a byte is answered 408 and
  closed;
- past ``max_connections`` open at once, a new connection is answered 503 and closed.

Idle keep-alive connections are closed by uvicorn's ``timeout_keep_alive``.
"""

from __future__ import annotations

import asyncio
import json
import logging
import random
import resource
from dataclasses import dataclass
from typing import Any

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

__all__ = ["SocketLimits", "bounded_http", "raise_open_files_limit"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SocketLimits:
    """What one connection may hold, and how many may be open."""

    max_header_bytes: int = 64 * 1024
    header_seconds: float = 10.0
    body_stall_seconds: float = 10.0
    max_connections: int = 4096


def raise_open_files_limit(wanted: int) -> None:
    """Raise this process's soft ``RLIMIT_NOFILE`` towards ``wanted`` (never past the hard one)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    target = wanted if hard == resource.RLIM_INFINITY else min(wanted, hard)
    if target > soft:
        resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))


_REASONS = {
    408: b"Request Timeout",
    431: b"Request Header Fields Too Large",
    503: b"Service Unavailable",
}


def _answer(status: int, detail: str) -> bytes:
    body = json.dumps(
        {
            "type": "about:blank",
            "title": _REASONS[status].decode(),
            "status": status,
            "detail": detail,
        }
    ).encode()
    head = (
        f"HTTP/1.1 {status} {_REASONS[status].decode()}\r\n"
        "content-type: application/problem+json\r\n"
        f"content-length: {len(body)}\r\nconnection: close\r\n\r\n"
    )
    return head.encode() + body


class _Bounded(HttpToolsProtocol):
    bounds: SocketLimits = SocketLimits()

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._in_headers = True
        self._header_bytes = 0
        self._parsed = 0
        self._timer: asyncio.TimerHandle | None = None

    def _arm(self, seconds: float, status: int, detail: str) -> None:
        self._disarm()
        self._timer = self.loop.call_later(seconds, self._refuse, status, detail)

    def _disarm(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _refuse(self, status: int, detail: str) -> None:
        self._timer = None
        if self.transport.is_closing():
            return
        if not self._in_headers and self.flow.read_paused:
            # The app has not read what came yet: the body waits on the app, not the client.
            self._arm(self.bounds.body_stall_seconds, status, detail)
            return
        if self.cycle is None or not self.cycle.response_started:
            self.transport.write(_answer(status, detail))
        self.transport.close()

    def _header_deadline(self) -> None:
        seconds = self.bounds.header_seconds
        # Spread by up to a tenth: thousands of connections opened together must not all be
        # closed in one turn of the event loop, with every other request waiting behind them.
        self._arm(
            seconds * random.uniform(1.0, 1.1),
            408,
            f"the request's headers did not arrive within {seconds:g} s",
        )

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        if len(self.server_state.connections) >= self.bounds.max_connections:
            transport.write(_answer(503, "too many open connections; try again"))
            transport.close()
            return
        super().connection_made(transport)
        self._header_deadline()

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        if self.transport is not None:
            super().connection_lost(exc)

    def _too_large(self) -> None:
        self._disarm()
        limit = self.bounds.max_header_bytes
        _log.warning("refused a request whose headers passed %d bytes", limit)
        self.transport.write(_answer(431, f"the request's headers pass {limit} bytes"))
        self.transport.close()

    def data_received(self, data: bytes) -> None:
        # Two counts, for two ways to send too much: the reads while headers are arriving
        # bound one endless header across many reads (the parser would keep it all), and
        # the parsed lengths (``_add``) bound many headers inside one read.
        if self._in_headers:
            self._header_bytes += len(data)
        elif self._timer is not None:
            seconds = self.bounds.body_stall_seconds
            self._arm(seconds, 408, f"the request's body stalled for {seconds:g} s")
        super().data_received(data)
        closing = self.transport.is_closing()
        if not closing and self._in_headers and self._header_bytes > self.bounds.max_header_bytes:
            self._too_large()

    def send_400_response(self, msg: str) -> None:
        if self._parsed > self.bounds.max_header_bytes:  # _add stopped the parser
            self._too_large()
        else:
            super().send_400_response(msg)

    def _add(self, size: int) -> None:
        self._parsed += size
        if self._parsed > self.bounds.max_header_bytes:
            raise ValueError("headers too large")  # the parser stops; send_400_response answers

    def on_url(self, url: bytes) -> None:
        self._add(len(url))
        super().on_url(url)

    def on_header(self, name: bytes, value: bytes) -> None:
        self._add(len(name) + len(value) + 4)
        super().on_header(name, value)

    def on_message_begin(self) -> None:
        # A new request's first byte: its headers start counting (the rest of an earlier
        # body, answered before it was read, is that body's, not this one's headers).
        super().on_message_begin()
        self._in_headers = True
        self._parsed = 0
        self._header_deadline()

    def on_headers_complete(self) -> None:
        self._in_headers = False
        self._header_bytes = 0
        super().on_headers_complete()
        # Until the message is complete (at once, for a request without a body).
        seconds = self.bounds.body_stall_seconds
        self._arm(seconds, 408, f"the request's body stalled for {seconds:g} s")

    def on_message_complete(self) -> None:
        self._disarm()
        super().on_message_complete()


def bounded_http(limits: SocketLimits) -> type[HttpToolsProtocol]:
    """uvicorn's httptools protocol held to ``limits`` (``uvicorn.Config(http=…)``)."""
    return type("BoundedHttpProtocol", (_Bounded,), {"bounds": limits})
