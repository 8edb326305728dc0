"""``arcball-render serve``: the HTTP service on uvicorn."""

from __future__ import annotations

import contextlib
import enum
import faulthandler
import io
import logging
import os
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Annotated, NoReturn

import typer

from ..hosts import is_loopback
from .common import LimitsOption, read_limits

__all__ = ["Auth", "serve"]


class LogFormat(enum.StrEnum):
    text = "text"
    json = "json"


class Auth(enum.StrEnum):
    required = "required"
    off = "off"


def _refuse(message: str) -> NoReturn:
    """One line on stderr and exit status 2: a setting the service cannot start with."""
    typer.echo(f"arcball-render serve: {message}", err=True)
    raise typer.Exit(2)


def serve(
    host: Annotated[str, typer.Option(help="Address to listen on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(min=0, max=65535, help="Port (0 picks a free one).")] = 8000,
    data_dir: Annotated[
        Path,
        typer.Option(
            help="Job state (SQLite) unless --database names a server; the store unless "
            "--store names one; this node's scratch."
        ),
    ] = Path("data"),
    database: Annotated[
        str | None,
        typer.Option(
            envvar="ARCBALL_DATABASE",
            help="The job database every API node shares: postgresql://USER@HOST:PORT/DB "
            "(a password from PGPASSWORD or ~/.pgpass); default: --data-dir/jobs.sqlite3.",
        ),
    ] = None,
    node: Annotated[
        str | None,
        typer.Option(
            envvar="ARCBALL_NODE", help="This node's name in the metrics; default: the host name."
        ),
    ] = None,
    store: Annotated[
        str | None,
        typer.Option(
            help="Where frames, USD and previews live: a folder or s3://BUCKET/PREFIX "
            "(credentials from AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY); default: --data-dir."
        ),
    ] = None,
    s3_endpoint: Annotated[
        str | None,
        typer.Option(
            envvar="AWS_ENDPOINT_URL",
            help="An S3-compatible endpoint (MinIO, Ceph…); default: AWS.",
        ),
    ] = None,
    s3_region: Annotated[
        str | None, typer.Option(envvar="AWS_REGION", help="The bucket's region.")
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="An existing Dask scheduler, e.g. tcp://HOST:8786; default: a local cluster."
        ),
    ] = None,
    tls_ca_file: Annotated[
        Path | None, typer.Option(help="The CA that signed the scheduler's certificate.")
    ] = None,
    tls_cert: Annotated[
        Path | None, typer.Option(help="This client's certificate for a TLS scheduler.")
    ] = None,
    tls_key: Annotated[Path | None, typer.Option(help="Its private key.")] = None,
    workers: Annotated[
        int, typer.Option(min=1, max=64, help="Worker processes of the local cluster.")
    ] = 2,
    limits: LimitsOption = None,
    auth: Annotated[
        Auth | None,
        typer.Option(
            help="required: every route but /healthz, the docs and the page needs a bearer "
            "token (`arcball-render token create`). Default: off on a loopback address, "
            "required on any other."
        ),
    ] = None,
    insecure: Annotated[
        bool, typer.Option(help="Allow --auth off on an address other than loopback.")
    ] = False,
    cors_origin: Annotated[
        list[str] | None,
        typer.Option(help="An origin allowed to call from a browser (repeatable); default: none."),
    ] = None,
    allowed_host: Annotated[
        list[str] | None,
        typer.Option(help="A Host header to answer (repeatable); default: any."),
    ] = None,
    webhook_host: Annotated[
        list[str] | None,
        typer.Option(help="A host webhooks may notify (repeatable); default: loopback only."),
    ] = None,
    log_format: Annotated[
        LogFormat,
        typer.Option(
            help="text (uvicorn's lines) or json: one object per line, with the request id "
            "and the job id wherever there is one."
        ),
    ] = LogFormat.text,
    retention_days: Annotated[
        float | None,
        typer.Option(
            min=0.0,
            help="Delete finished jobs this many days old (and the oldest first while the "
            "store is over max_store_bytes); default: keep them until deleted.",
        ),
    ] = None,
) -> None:
    """Run the HTTP service (FastAPI on uvicorn; OpenAPI docs at /docs).

    SIGTERM or SIGINT stops it cleanly: no new jobs, the running ones back in the queue with
    their frames kept, open event streams closed with a final event, exit 0.
    """
    # ``kill -USR1`` writes every thread's stack to stderr: how a server that hangs is read
    # (not where stderr is no file, as when the command runs inside another program).
    with contextlib.suppress(io.UnsupportedOperation):
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    from ..api.cluster import start_local_cluster
    from ..api.settings import ClusterTLS, Settings
    from ..database import DatabaseUnavailableError, is_database_url, open_database
    from ..storage import StoreError

    chosen = read_limits(limits)
    required = (auth or (Auth.off if is_loopback(host) else Auth.required)) is Auth.required
    if not required and not is_loopback(host) and not insecure:
        _refuse(
            f"{host} is not a loopback address: anyone who reaches it could use the service. "
            "Serve with --auth required (and tokens from `arcball-render token create`), or "
            "say --insecure to run without auth anyway."
        )
    settings = Settings(
        data_dir=data_dir,
        database=database,
        node=node,
        store=store,
        s3_endpoint=s3_endpoint,
        s3_region=s3_region,
        scheduler=scheduler,
        tls=ClusterTLS(tls_ca_file, tls_cert, tls_key),
        workers=workers,
        auth=required,
        cors_origins=tuple(cors_origin or ()),
        allowed_hosts=tuple(allowed_host or ()),
        webhook_hosts=tuple(webhook_host or ()),
        retention_days=retention_days,
        limits=chosen,
    )
    if database is not None and not is_database_url(database):
        _refuse(f"--database {database}: not a postgresql://USER@HOST:PORT/DB address")
    try:
        settings.store_spec().open().check()
        open_database(settings.database_spec()).close()
    except (StoreError, DatabaseUnavailableError) as exc:
        _refuse(str(exc))
    # Its workers start while the application's modules are imported.
    local_cluster = None if settings.scheduler else start_local_cluster(settings.workers)
    import uvicorn

    from ..api.app import begin_stop, create_app
    from ..api.connections import SocketLimits, bounded_http, raise_open_files_limit
    from ..api.logformat import log_config

    app = create_app(settings, local_cluster)

    class Server(uvicorn.Server):
        def handle_exit(self, sig: int, frame: FrameType | None) -> None:
            begin_stop(app)  # before uvicorn waits on the open event streams
            super().handle_exit(sig, frame)

        @contextlib.contextmanager
        def capture_signals(self) -> Iterator[None]:
            # uvicorn's own re-raises the signal once it has stopped, so a clean stop would
            # end by the signal's default action; a stopped service exits 0 instead.
            handled = (signal.SIGINT, signal.SIGTERM)
            previous = {sig: signal.signal(sig, self.handle_exit) for sig in handled}
            try:
                yield
            finally:
                for sig, handler in previous.items():
                    signal.signal(sig, handler)

    sockets = SocketLimits(
        max_header_bytes=chosen.max_header_bytes,
        header_seconds=chosen.max_header_seconds,
        body_stall_seconds=chosen.max_body_stall_seconds,
        max_connections=chosen.max_connections,
    )
    # Each connection holds a descriptor, and the cluster, the store and SQLite need theirs.
    raise_open_files_limit(chosen.max_connections + 1024)
    config = uvicorn.Config(
        app,
        host=host,
        port=port,
        log_level="info",
        log_config=log_config(log_format.value) or uvicorn.config.LOGGING_CONFIG,
        timeout_graceful_shutdown=5,
        timeout_keep_alive=5,
        http=bounded_http(sockets),
    )
    server = Server(config)
    server.run()
    # The lifespan has closed the cluster, the store and the database. What is left is the
    # interpreter's teardown of USD, numba, LLVM and Dask: a second of every stop, for nothing.
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0 if server.started else 3)  # 3: uvicorn's status for a failed startup
