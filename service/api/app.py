"""The FastAPI application: job state in SQLite, frames rendered on a Dask cluster."""

from __future__ import annotations

from collections.abc import AsyncIterator
from concurrent.futures import Future
from contextlib import asynccontextmanager

from distributed import Client
from fastapi import Depends, FastAPI
from fastapi.middleware.cors import CORSMiddleware
from prometheus_client import CollectorRegistry

from .. import __version__
from ..accounts import RateLimiter, TokenStore
from ..database import open_database
from ..jobs.artifacts import JobArtifacts
from ..jobs.assets import AssetLibrary, AssetQuota
from ..jobs.leader import Leadership, Lease
from ..jobs.retention import Retention
from ..jobs.runner import JobRunner
from ..jobs.store import JobStore
from ..jobs.telemetry import RunnerMetrics
from ..jobs.webhooks import Notifier
from ..motion import compile_reduction
from . import (
    analysis,
    assets,
    batches,
    catalog,
    channels,
    files,
    jobs,
    pricing,
    session,
    telemetry,
    watch,
)
from .cluster import LocalWorkers, start_local_cluster
from .head import HeadAsGet
from .problems import AllowedHosts, BodyLimit, install_problem_handlers, problems
from .schema import install_openapi
from .settings import Settings
from .state import AppState, authenticate
from .streams import EventStreams
from .telemetry import RequestTelemetry, ServiceGauges
from .web import mount_web

__all__ = ["begin_stop", "create_app"]


DESCRIPTION = """
Arcball drag paths and turntables rendered into USD animations and EXR frames.

The web page at `/` records drags with the mouse and renders them. POST a drag path to
`/v1/keyframes` for the math alone, or a job to `/v1/jobs` to render it;
follow `/v1/jobs/{id}/events` (Server-Sent Events) and download the results. Every error is
`application/problem+json` (RFC 9457). The limits in force are at `/v1/limits`.

With `serve --auth required` (the default on any address but loopback), every route but
`/healthz`, these docs and the page needs `Authorization: Bearer TOKEN`; make tokens with
`arcball-render token create NAME`. A caller sees their own jobs and batches (an admin's
token sees all); anyone else's answer 404.
"""


def create_app(settings: Settings, local_cluster: Future[LocalWorkers] | None = None) -> FastAPI:
    """The service, with its cluster joined, or started for the app's lifetime: the local
    cluster ``local_cluster`` is starting, when given (one lifetime only, as it is closed at
    its end)."""
    registry = CollectorRegistry()  # the app's own: two apps in one process count apart

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        compile_reduction()
        cluster = None
        if settings.scheduler:
            client = Client(settings.scheduler, security=settings.tls.security())
        else:
            local = (local_cluster or start_local_cluster(settings.workers)).result()
            cluster = local.cluster
            client = Client(cluster, security=local.security)
        artifacts = JobArtifacts(settings.store_spec().open())
        artifacts.store.check()
        database = open_database(settings.database_spec())
        store = JobStore(database, size_of=artifacts.frames.size)
        retention = Retention(
            store, artifacts, settings.retention_days, settings.limits.max_store_bytes
        )
        tokens = TokenStore(database)
        notifier = Notifier(store, tokens.webhook_secret)
        limits = settings.limits
        quota = AssetQuota(
            limits.max_assets_per_owner, limits.max_asset_bytes_per_owner, limits.max_store_bytes
        )
        library = AssetLibrary(
            store.assets, artifacts.store, settings.data_dir / "asset-cache", quota
        )
        runner = JobRunner(
            store,
            artifacts,
            settings.data_dir / "staging",
            client,
            settings.limits,
            retention,
            library,
            settings.retries,
            notifier.job_ended,
            RunnerMetrics(registry),
        )
        leadership = Leadership(Lease(database, settings.node_name()), runner)
        rate = settings.limits.max_requests_per_minute
        limiter = RateLimiter(rate) if rate else None
        streams = EventStreams(
            settings.limits.max_event_streams, settings.limits.max_event_streams_per_owner
        )
        state = AppState(
            settings,
            store,
            artifacts,
            runner,
            leadership,
            retention,
            tokens,
            library,
            streams,
            registry,
            limiter,
        )
        registry.register(ServiceGauges(state))
        app.state.arcball = state
        notifier.start()
        leadership.start()
        try:
            yield
        finally:
            # Running jobs go back to the queue before the cluster goes away, so their
            # outstanding chunks end as canceled rather than as failed.
            leadership.stop()
            notifier.stop()
            client.close()
            if cluster is not None:
                cluster.close()
            database.close()

    app = FastAPI(
        title="arcball-render", version=__version__, description=DESCRIPTION, lifespan=lifespan
    )
    install_problem_handlers(app)
    install_openapi(app)
    app.add_middleware(
        BodyLimit,
        max_bytes=settings.limits.max_body_bytes,
        streamed={assets.UPLOAD_PATH: "POST"},
    )
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(settings.cors_origins),
            allow_methods=["GET", "POST", "PATCH", "DELETE"],
            allow_headers=["Authorization", "Content-Type", "Idempotency-Key", "Last-Event-ID"],
            expose_headers=[
                "Location",
                "Retry-After",
                "ETag",
                "Content-Range",
                files.VERSION_HEADER,
                *channels.LAYER_HEADERS,
            ],
        )
    if settings.allowed_hosts:
        app.add_middleware(AllowedHosts, hosts=settings.allowed_hosts)
    app.add_middleware(HeadAsGet)
    app.add_middleware(RequestTelemetry, registry=registry)
    app.include_router(catalog.health)
    app.include_router(telemetry.router)
    app.include_router(session.router)
    for module in (catalog, analysis, pricing, jobs, watch, batches, files, channels, assets):
        app.include_router(
            module.router, dependencies=[Depends(authenticate)], responses=problems(401)
        )
    mount_web(app)
    return app


def begin_stop(app: FastAPI) -> None:
    """The first step of a stop (SIGTERM, SIGINT), before the server drains its connections:
    new jobs are refused, event streams end with a ``shutdown`` event, the runner lets go."""
    state: AppState | None = getattr(app.state, "arcball", None)
    if state is not None:
        state.runner.request_stop()
