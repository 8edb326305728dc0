"""Webhooks: a signed JSON event POSTed when a job ends, retried with backoff, never in the
runner's way.

Each event is signed with its owner's webhook secret, ``X-Arcball-Signature: sha256=HEX``
being the HMAC-SHA256 of the exact body. Deliveries run on a small pool of their own; a
receiver that is down or slow delays only its own retries, for at most ``retry_for_s``.
Every attempt is written to the job's log as a ``webhook`` event.
"""

from __future__ import annotations

import hashlib
import heapq
import hmac
import ipaddress
import itertools
import json
import logging
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime
from urllib.parse import urlsplit

import httpx

from .models import JobCreate, JobStatus
from .store import JobRow, JobStore

__all__ = ["Notifier", "is_loopback", "sign", "target_problem"]

log = logging.getLogger(__name__)

SIGNATURE = "X-Arcball-Signature"


def sign(secret: str, body: bytes) -> str:
    """The signature header's value for ``body``: ``sha256=`` and the HMAC in hex."""
    return "sha256=" + hmac.new(secret.encode(), body, hashlib.sha256).hexdigest()


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address, IPv6 in brackets or not) is this machine."""
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return host == "localhost"


def target_problem(url: str, allowed_hosts: Sequence[str]) -> str | None:
    """Why the service will not notify ``url``, or None: it must be http(s), and its host
    loopback or one of ``allowed_hosts``."""
    parts = urlsplit(url)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        return f"{url!r} is not an http:// or https:// URL"
    host = parts.hostname.lower()
    if not (is_loopback(host) or host in {h.lower() for h in allowed_hosts}):
        allowed = ", ".join(["loopback", *allowed_hosts])
        return f"the service may notify these hosts only: {allowed} (serve --webhook-host adds one)"
    return None


@dataclass(order=True)
class _Attempt:
    due: float
    order: int
    delivery: _Delivery = field(compare=False)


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


class Notifier:
    """Sends the webhook events of jobs that end.

    Parameters
    ----------
    store : JobStore
        Where each attempt is logged.
    secret_of : callable
        An owner's webhook secret.
    retry_for_s : float
        How long a delivery is retried (1 s, 2 s, 4 s … apart) before it is given up.
    timeout_s : float
        How long one attempt waits for the receiver.
    """

    def __init__(
        self,
        store: JobStore,
        secret_of: Callable[[str], str],
        retry_for_s: float = 300.0,
        timeout_s: float = 5.0,
        senders: int = 4,
    ) -> None:
        self.store = store
        self.secret_of = secret_of
        self.retry_for_s = retry_for_s
        self._client = httpx.Client(timeout=timeout_s, follow_redirects=False)
        self._pool = ThreadPoolExecutor(senders, thread_name_prefix="webhook")
        self._queue: list[_Attempt] = []
        self._order = itertools.count()
        self._wake = threading.Condition()
        self._stopped = False
        self._thread = threading.Thread(target=self._loop, name="webhooks", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        """Stop sending; deliveries still waiting are dropped (and say so in the log)."""
        with self._wake:
            self._stopped = True
            self._wake.notify()
        self._thread.join(timeout=5)
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._client.close()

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
        self._schedule(_Delivery(job.id, notify.url, event, body, secret), time.monotonic())

    def _schedule(self, delivery: _Delivery, due: float) -> None:
        with self._wake:
            heapq.heappush(self._queue, _Attempt(due, next(self._order), delivery))
            self._wake.notify()

    def _loop(self) -> None:
        while True:
            with self._wake:
                while not self._stopped and (
                    not self._queue or self._queue[0].due > time.monotonic()
                ):
                    wait = self._queue[0].due - time.monotonic() if self._queue else None
                    self._wake.wait(wait)
                if self._stopped:
                    return
                attempt = heapq.heappop(self._queue)
            self._pool.submit(self._send, attempt.delivery)

    def _send(self, delivery: _Delivery) -> None:
        delivery.attempts += 1
        headers = {
            "Content-Type": "application/json",
            "User-Agent": "arcball-render",
            "X-Arcball-Event": delivery.event,
            "X-Arcball-Delivery": delivery.id,
            SIGNATURE: sign(delivery.secret, delivery.body),
        }
        record: dict[str, object] = {"url": delivery.url, "attempt": delivery.attempts}
        try:
            response = self._client.post(delivery.url, content=delivery.body, headers=headers)
            delivered = response.is_success
            record["status"] = response.status_code
        except httpx.HTTPError as exc:
            delivered = False
            record["error"] = f"{exc.__class__.__name__}: {exc}"
        backoff = 2.0 ** (delivery.attempts - 1)
        retry = not delivered and time.monotonic() + backoff - delivery.first <= self.retry_for_s
        record["outcome"] = "delivered" if delivered else ("will retry" if retry else "given up")
        try:
            self.store.log_event(delivery.job_id, "webhook", record)
        except Exception:  # the job may have been deleted meanwhile
            log.info("webhook for job %s: %s", delivery.job_id, record)
        if retry:
            self._schedule(delivery, time.monotonic() + backoff)
