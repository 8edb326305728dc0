"""The web page (``clients/web``): ``/`` is the page, ``/web/…`` its modules and styles.

The page talks to the service over HTTP only, like any other client; the service just hands
out its files. ``ARCBALL_WEB_DIR`` points elsewhere (a packaged install, a development copy).
"""

from __future__ import annotations

import os
from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

__all__ = ["WEB_DIR", "mount_web"]

#: Where the page's files live.
WEB_DIR = Path(
    os.environ.get("ARCBALL_WEB_DIR", Path(__file__).resolve().parents[2] / "clients" / "web")
)

router = APIRouter(include_in_schema=False)


@router.get("/")
def index() -> FileResponse:
    """The page that records drags and renders them."""
    return FileResponse(WEB_DIR / "index.html", headers={"Cache-Control": "no-cache"})


def mount_web(app: FastAPI) -> None:
    """Serve the page at ``/`` and its files under ``/web``, when they are there."""
    if not (WEB_DIR / "index.html").is_file():
        return
    app.include_router(router)
    app.mount("/web", StaticFiles(directory=WEB_DIR), name="web")
