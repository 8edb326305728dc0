"""``arcball-render serve``: the HTTP service on uvicorn."""

from __future__ import annotations

from pathlib import Path
from types import FrameType
from typing import Annotated

import typer

from .common import fail, read_text

__all__ = ["serve"]


def serve(
    host: Annotated[str, typer.Option(help="Address to listen on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(min=0, max=65535, help="Port (0 picks a free one).")] = 8000,
    data_dir: Annotated[Path, typer.Option(help="Job state, artifacts and per-job files.")] = Path(
        "data"
    ),
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="An existing Dask scheduler, e.g. tcp://HOST:8786; default: a local cluster."
        ),
    ] = None,
    workers: Annotated[
        int, typer.Option(min=1, max=64, help="Worker processes of the local cluster.")
    ] = 2,
    limits: Annotated[
        Path | None,
        typer.Option(help="A JSON file overriding any of the limits shown at /v1/limits."),
    ] = None,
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
    from pydantic import ValidationError

    from ..api import Limits, Settings, begin_stop, create_app

    chosen = Limits()
    if limits is not None:
        try:
            chosen = Limits.model_validate_json(read_text(limits))
        except ValidationError as exc:
            first = exc.errors()[0]
            fail(f"{limits}: {'.'.join(map(str, first['loc'])) or 'body'}: {first['msg']}")
    settings = Settings(
        data_dir=data_dir,
        scheduler=scheduler,
        workers=workers,
        retention_days=retention_days,
        limits=chosen,
    )
    app = create_app(settings)

    class Server(uvicorn.Server):
        def handle_exit(self, sig: int, frame: FrameType | None) -> None:
            begin_stop(app)  # before uvicorn waits on the open event streams
            super().handle_exit(sig, frame)

    config = uvicorn.Config(
        app, host=host, port=port, log_level="info", timeout_graceful_shutdown=5
    )
    Server(config).run()
