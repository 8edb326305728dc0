"""The FastAPI application: job state in SQLite, frames rendered on a Dask cluster."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from distributed import Client, LocalCluster
from fastapi import FastAPI

from .. import __version__
from ..jobs.artifacts import JobArtifacts
from ..jobs.retention import Retention
from ..jobs.runner import JobRunner
from ..jobs.store import JobStore
from . import batches, catalog, files, jobs
from .problems import BodyLimit, install_problem_handlers
from .schema import install_openapi
from .settings import Settings
from .state import AppState
from .web import mount_web

__all__ = ["begin_stop", "create_app"]

DESCRIPTION = """
Arcball drag paths and turntables rendered into USD animations and EXR frames.

The web page at `/` records drags with the mouse and renders them. POST a drag path to
`/v1/keyframes` for the math alone, or a job to `/v1/jobs` to render it;
follow `/v1/jobs/{id}/events` (Server-Sent Events) and download the results. Every error is
`application/problem+json` (RFC 9457). The limits in force are at `/v1/limits`.
"""


def create_app(settings: Settings) -> FastAPI:
    """The service, with its cluster started (or joined) for the app's lifetime."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        cluster = None
        if settings.scheduler:
            client = Client(settings.scheduler)
        else:
            cluster = LocalCluster(
                n_workers=settings.workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                preload=["service.jobs.worker_setup"],
            )
            client = Client(cluster)
        artifacts = JobArtifacts(settings.store_spec().open())
        artifacts.store.check()
        store = JobStore(settings.data_dir / "jobs.sqlite3", size_of=artifacts.frames.size)
        retention = Retention(
            store, artifacts, settings.retention_days, settings.limits.max_store_bytes
        )
        runner = JobRunner(
            store,
            artifacts,
            settings.data_dir / "staging",
            client,
            settings.limits,
            retention,
            settings.retries,
        )
        app.state.arcball = AppState(settings, store, artifacts, runner, retention)
        runner.start()
        try:
            yield
        finally:
            # The running job goes back to the queue before the cluster goes away, so its
            # outstanding chunks end as canceled rather than as failed.
            runner.stop()
            client.close()
            if cluster is not None:
                cluster.close()
            store.close()

    app = FastAPI(
        title="arcball-render", version=__version__, description=DESCRIPTION, lifespan=lifespan
    )
    install_problem_handlers(app)
    install_openapi(app)
    app.add_middleware(BodyLimit, max_bytes=settings.limits.max_body_bytes)
    for module in (catalog, jobs, batches, files):
        app.include_router(module.router)
    mount_web(app)
    return app


def begin_stop(app: FastAPI) -> None:
    """The first step of a stop (SIGTERM, SIGINT), before the server drains its connections:
    new jobs are refused, event streams end with a ``shutdown`` event, the runner lets go."""
    state: AppState | None = getattr(app.state, "arcball", None)
    if state is not None:
        state.runner.request_stop()
