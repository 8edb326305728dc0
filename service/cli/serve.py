"""``arcball-render serve``: the HTTP service on uvicorn."""

from __future__ import annotations

from pathlib import Path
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
) -> None:
    """Run the HTTP service (FastAPI on uvicorn; OpenAPI docs at /docs)."""
    import uvicorn
    from pydantic import ValidationError

    from ..api import Limits, Settings, create_app

    chosen = Limits()
    if limits is not None:
        try:
            chosen = Limits.model_validate_json(read_text(limits))
        except ValidationError as exc:
            first = exc.errors()[0]
            fail(f"{limits}: {'.'.join(map(str, first['loc'])) or 'body'}: {first['msg']}")
    app = create_app(
        Settings(data_dir=data_dir, scheduler=scheduler, workers=workers, limits=chosen)
    )
    uvicorn.run(app, host=host, port=port, log_level="info")
