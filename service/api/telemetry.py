"""What an operator watches: ``GET /metrics`` (Prometheus' text format), ``GET /readyz``, and
the request id every answer and log line carries.

The metrics are the runner's counters (:mod:`service.jobs.telemetry`), each request's latency
by route and status (timed to the answer's first byte, so that an event stream counts as
answered when it starts), and gauges read at each scrape: jobs by status, the queue, workers,
stored bytes and which node leads.
"""

from __future__ import annotations

import contextvars
import re
import secrets
import time
from collections.abc import Iterator
from typing import Any

from fastapi import APIRouter, Response
from prometheus_client import CONTENT_TYPE_LATEST, CollectorRegistry, Histogram, generate_latest
from prometheus_client.core import GaugeMetricFamily, Metric
from prometheus_client.registry import Collector
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from ..jobs.models import JobStatus
from .problems import Problem, problems
from .state import AppState, Caller, State

__all__ = [
    "REQUEST_ID",
    "RequestTelemetry",
    "ServiceGauges",
    "current_ids",
    "router",
]

router = APIRouter(tags=["service"])

#: The header a request's id travels in, both ways (a caller's own id is kept).
REQUEST_ID = "X-Request-ID"
_request_id: contextvars.ContextVar[str | None] = contextvars.ContextVar("request", default=None)
_job_id: contextvars.ContextVar[str | None] = contextvars.ContextVar("job", default=None)
_GOOD_ID = re.compile(r"^[A-Za-z0-9._:-]{1,128}$")
_JOB_PATH = re.compile(r"^/v1/jobs/([0-9a-f]{32})(?:/|$)")
#: From a cached answer (a millisecond) to a large upload checked in a child (a minute).
LATENCY_BUCKETS = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 30.0)


def current_ids() -> dict[str, str]:
    """The request id and job id of the request being answered, where there are ones."""
    ids = {"request_id": _request_id.get(), "job_id": _job_id.get()}
    return {key: value for key, value in ids.items() if value}


class RequestTelemetry:
    """ASGI middleware: gives each request an id (its caller's ``X-Request-ID``, or a new
    one), answers with it, and times the request to its first byte by route and status."""

    def __init__(self, app: ASGIApp, registry: CollectorRegistry) -> None:
        self.app = app
        self.latency = Histogram(
            "arcball_request_seconds",
            "Seconds from a request to its answer's first byte, by route and status.",
            ["method", "route", "status"],
            buckets=LATENCY_BUCKETS,
            registry=registry,
        )

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        given = dict(scope["headers"]).get(REQUEST_ID.lower().encode(), b"").decode("latin-1")
        request_id = given if _GOOD_ID.match(given) else secrets.token_hex(8)
        job = _JOB_PATH.match(scope["path"])
        tokens = (_request_id.set(request_id), _job_id.set(job.group(1) if job else None))
        began = time.perf_counter()

        async def answer(message: Message) -> None:
            if message["type"] == "http.response.start":
                message["headers"] = [
                    *message.get("headers", []),
                    (REQUEST_ID.lower().encode(), request_id.encode()),
                ]
                route = getattr(scope.get("route"), "path", "unmatched")  # never the raw path
                labels = (scope["method"], route, str(message["status"]))
                self.latency.labels(*labels).observe(time.perf_counter() - began)
            await send(message)

        try:
            await self.app(scope, receive, answer)
        finally:
            _request_id.reset(tokens[0])
            _job_id.reset(tokens[1])


class ServiceGauges(Collector):
    """What is read at each scrape: jobs by status, the queue, workers, bytes, the leader."""

    def __init__(self, state: AppState) -> None:
        self.state = state
        self.node = state.settings.node_name()

    def collect(self) -> Iterator[Metric]:
        store, runner = self.state.store, self.state.runner
        counts = store.count_by_status()
        jobs = GaugeMetricFamily("arcball_jobs", "Jobs by status.", labels=["status"])
        for status in JobStatus:
            jobs.add_metric([status.value], counts.get(status, 0))
        yield jobs
        queued = counts.get(JobStatus.queued, 0)
        yield GaugeMetricFamily("arcball_queue_length", "Jobs waiting to run.", value=queued)
        workers = runner.worker_count()
        yield GaugeMetricFamily("arcball_workers", "Dask workers connected.", value=workers)
        stored = store.stored_bytes()
        yield GaugeMetricFamily("arcball_store_bytes", "Bytes the store holds.", value=stored)
        leader = GaugeMetricFamily(
            "arcball_leader", "1 on the node that runs the queue, 0 on the others.", labels=["node"]
        )
        leader.add_metric([self.node], 1.0 if self.state.leadership.leading else 0.0)
        yield leader


@router.get(
    "/metrics",
    response_class=Response,
    responses={200: {"content": {CONTENT_TYPE_LATEST: {}}}, **problems(401, 403)},
)
def metrics(state: State, caller: Caller) -> Response:
    """The service's metrics in Prometheus' text format (with auth on, an admin's token)."""
    if not caller.admin:
        raise Problem(403, "the metrics are an admin's: use a token made with --admin")
    return Response(generate_latest(state.metrics), media_type=CONTENT_TYPE_LATEST)


def _scheduler(state: AppState) -> None:
    status = state.runner.client.status
    if status != "running":
        raise ConnectionError(f"the Dask client is {status}")


def _checks(state: AppState) -> dict[str, str | None]:
    """Each dependency and what is wrong with it (None: reachable)."""
    found: dict[str, str | None] = {}
    for name, check in (
        ("database", state.store.ping),
        ("store", state.artifacts.store.check),
        ("scheduler", lambda: _scheduler(state)),
    ):
        try:
            check()
            found[name] = None
        except Exception as exc:  # whatever it is, this dependency is not there
            found[name] = f"{exc.__class__.__name__}: {exc}"
    return found


@router.get("/readyz", responses=problems(503))
def readyz(state: State) -> dict[str, Any]:
    """Whether the job database, the store and the scheduler answer; a 503 names those that
    do not (``/healthz`` says only that the process is alive)."""
    checks = _checks(state)
    failing = [f"{name} unreachable ({error})" for name, error in checks.items() if error]
    if state.stopping:
        failing.append("the service is stopping")
    if failing:
        raise Problem(503, f"not ready: {'; '.join(failing)}", headers={"Retry-After": "5"})
    return {"status": "ready", "checks": dict.fromkeys(checks, "ok")}
