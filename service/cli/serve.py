"""``arcball-render serve``: the HTTP service on uvicorn."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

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
) -> None:
    """Run the HTTP service (FastAPI on uvicorn; OpenAPI docs at /docs)."""
    import uvicorn

    from ..api import Settings, create_app

    app = create_app(Settings(data_dir=data_dir, scheduler=scheduler, workers=workers))
    uvicorn.run(app, host=host, port=port, log_level="info")
