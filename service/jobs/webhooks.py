"""Webhooks: a signed JSON event POSTed when a job ends, retried with backoff, never in the
runner's way.

Each event is signed with its owner's webhook secret, ``X-Arcball-Signature: sha256=HEX``
being the HMAC-SHA256 of the exact body. Deliveries run on a small pool of their own; a
receiver that is down or slow delays only its own retries, for at most ``retry_for_s``.
Every attempt is written to the job's log as a ``webhook`` event that says whether it was
delivered, never what answered: a token holder must not map the host's ports through it.
"""

from __future__ import annotations

import asyncio
import hashlib
import hmac
import json
import logging
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from urllib.parse import urlsplit

import httpx

from ..hosts import is_loopback
from .models import JobCreate, JobStatus
from .store import JobRow, JobStore

__all__ = ["Notifier", "sign", "target_problem"]

log = logging.getLogger(__name__)

SIGNATURE = "X-Arcball-Signature"


def sign(secret: str, body: bytes) -> str:
    """The signature header's value for ``body``: ``sha256=`` and the HMAC in hex."""
    return "sha256=" + hmac.new(secret.encode(), body, hashlib.sha256).hexdigest()


def target_problem(url: str, allowed_hosts: Sequence[str]) -> str | None:
    """Why the service will not notify ``url``, or None: it must be http(s), and its host
    loopback or one of ``allowed_hosts``."""
    if any(ord(c) < 0x21 or ord(c) == 0x7F for c in url):
        return "the URL holds spaces or control characters (CR, LF…)"
    parts = urlsplit(url)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        return f"{url!r} is not an http:// or https:// URL"
    try:
        parts.port  # noqa: B018 (it raises for a port out of range)
        httpx.URL(url)
    except (ValueError, httpx.InvalidURL) as exc:
        return f"{url!r} cannot be sent to: {exc}"
    host = parts.hostname.lower()
    if not (is_loopback(host) or host in {h.lower() for h in allowed_hosts}):
        allowed = ", ".join(["loopback", *allowed_hosts])
        return f"the service may notify these hosts only: {allowed} (serve --webhook-host adds one)"
    return None


@dataclass
class _Delivery:
    job_id: str
    url: str
    event: str
    body: bytes
    secret: str
    id: str = field(default_factory=lambda: uuid.uuid4().hex)
    first: float = field(default_factory=time.monotonic)
    attempts: int = 0

    @property
    def target(self) -> str:
        parts = urlsplit(self.url)
        return f"{parts.scheme}://{parts.netloc}"


class Notifier:
    """Sends the webhook events of jobs that end, on an event loop of its own.

    Each attempt has one deadline for all of it (connecting, sending, the answer) and reads
    at most ``answer_bytes`` of the answer, so a receiver that trickles or streams costs
    one task for ``timeout_s``. Attempts to one target (scheme, host and port) go one at a
    time, so a slow receiver holds only its own deliveries, never another's.

    Parameters
    ----------
    store : JobStore
        Where each attempt is logged.
    secret_of : callable
        An owner's webhook secret.
    retry_for_s : float
        How long a delivery is retried (1 s, 2 s, 4 s … apart) before it is given up.
    timeout_s : float
        How long one attempt may take, all of it.
    answer_bytes : int
        How much of a receiver's answer is read.
    """

    def __init__(
        self,
        store: JobStore,
        secret_of: Callable[[str], str],
        retry_for_s: float = 300.0,
        timeout_s: float = 5.0,
        answer_bytes: int = 4096,
    ) -> None:
        self.store = store
        self.secret_of = secret_of
        self.retry_for_s = retry_for_s
        self.timeout_s = timeout_s
        self.answer_bytes = answer_bytes
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="webhooks", daemon=True)
        self._client: httpx.AsyncClient | None = None
        self._targets: dict[str, asyncio.Lock] = {}
        self._tasks: set[asyncio.Task[None]] = set()

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        """Stop sending; deliveries still waiting are dropped."""

        async def close() -> None:
            for task in list(self._tasks):
                task.cancel()
            await asyncio.gather(*self._tasks, return_exceptions=True)
            if self._client is not None:
                await self._client.aclose()

        if self._thread.is_alive():
            asyncio.run_coroutine_threadsafe(close(), self._loop).result(timeout=5)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=5)

    def job_ended(
        self, job: JobRow, request: JobCreate, status: JobStatus, error: str | None
    ) -> None:
        """Queue the job's event if its request asked for one; returns at once."""
        notify = request.notify
        if notify is None or status.value not in notify.events:
            return
        event = f"job.{status.value}"
        base = f"/v1/jobs/{job.id}"
        document = {
            "event": event,
            "sent_at": datetime.now(UTC).isoformat(),
            "job": {
                "id": job.id,
                "owner": job.owner,
                "status": status.value,
                "error": error,
                "frames_total": job.frames_total,
                "scene": job.scene,
            },
            "links": {"self": base, "frames": f"{base}/frames", "zip": f"{base}/frames.zip"},
        }
        body = json.dumps(document).encode()
        try:
            secret = self.secret_of(job.owner)
        except KeyError:  # the owner's token was revoked: nothing to sign with
            self.store.log_event(job.id, "webhook", {"url": notify.url, "outcome": "not sent"})
            return
        self._schedule(_Delivery(job.id, notify.url, event, body, secret), 0.0)

    def _schedule(self, delivery: _Delivery, delay: float) -> None:
        def begin() -> None:
            task = self._loop.create_task(self._deliver(delivery))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)

        self._loop.call_soon_threadsafe(self._loop.call_later, delay, begin)

    async def _attempt(self, delivery: _Delivery) -> bool:
        """One attempt: whether it was delivered (what answered goes to the server's log only)."""
        if self._client is None:
            self._client = httpx.AsyncClient(follow_redirects=False, timeout=self.timeout_s)
        headers = {
            "Content-Type": "application/json",
            "User-Agent": "arcball-render",
            "X-Arcball-Event": delivery.event,
            "X-Arcball-Delivery": delivery.id,
            SIGNATURE: sign(delivery.secret, delivery.body),
        }
        try:
            async with asyncio.timeout(self.timeout_s):
                request = self._client.build_request(
                    "POST", delivery.url, content=delivery.body, headers=headers
                )
                response = await self._client.send(request, stream=True)
                try:
                    read = 0
                    async for chunk in response.aiter_raw():
                        read += len(chunk)
                        if read >= self.answer_bytes:
                            break
                finally:
                    await response.aclose()
        except TimeoutError:
            log.info("webhook %s: no answer within %g s", delivery.url, self.timeout_s)
            return False
        except (httpx.HTTPError, httpx.InvalidURL, ValueError, OSError) as exc:
            log.info("webhook %s: %s: %s", delivery.url, type(exc).__name__, exc)
            return False
        log.info("webhook %s: answered %d", delivery.url, response.status_code)
        return response.is_success

    async def _deliver(self, delivery: _Delivery) -> None:
        lock = self._targets.setdefault(delivery.target, asyncio.Lock())
        async with lock:
            delivery.attempts += 1
            delivered = await self._attempt(delivery)
        backoff = 2.0 ** (delivery.attempts - 1)
        retry = not delivered and time.monotonic() + backoff - delivery.first <= self.retry_for_s
        record = {
            "url": delivery.url,
            "attempt": delivery.attempts,
            "outcome": "delivered" if delivered else ("will retry" if retry else "given up"),
        }
        try:
            await asyncio.to_thread(self.store.log_event, delivery.job_id, "webhook", record)
        except Exception:  # the job may have been deleted meanwhile
            log.info("webhook for job %s: %s", delivery.job_id, record)
        if retry:
            self._schedule(delivery, backoff)
