"""``arcball-render serve``: the HTTP service on uvicorn."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Annotated

import typer

from .common import LimitsOption, read_limits

__all__ = ["serve"]


def serve(
    host: Annotated[str, typer.Option(help="Address to listen on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(min=0, max=65535, help="Port (0 picks a free one).")] = 8000,
    data_dir: Annotated[
        Path, typer.Option(help="Job state (SQLite), and the store unless --store names one.")
    ] = Path("data"),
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
    workers: Annotated[
        int, typer.Option(min=1, max=64, help="Worker processes of the local cluster.")
    ] = 2,
    limits: LimitsOption = None,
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

    SIGTERM or SIGINT stops it cleanly: no new jobs, the running one back in the queue with
    its frames kept, open event streams closed with a final event, exit 0.
    """
    import uvicorn

    from ..api import Settings, begin_stop, create_app
    from ..storage import StoreError

    chosen = read_limits(limits)
    settings = Settings(
        data_dir=data_dir,
        store=store,
        s3_endpoint=s3_endpoint,
        s3_region=s3_region,
        scheduler=scheduler,
        workers=workers,
        retention_days=retention_days,
        limits=chosen,
    )
    try:
        settings.store_spec().open().check()
    except StoreError as exc:
        raise typer.BadParameter(str(exc), param_hint="--store") from exc
    app = create_app(settings)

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

    config = uvicorn.Config(
        app, host=host, port=port, log_level="info", timeout_graceful_shutdown=5
    )
    Server(config).run()
