"""The web page (``clients/web``): ``/`` is the page, ``/web/…`` its modules and styles.

The page talks to the service over HTTP only, like any other client; the service just hands
out its files. ``ARCBALL_WEB_DIR`` points elsewhere (a packaged install, a development copy).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse

from .problems import Problem

__all__ = ["WEB_DIR", "mount_web"]

#: Where the page's files live.
WEB_DIR = Path(
    os.environ.get("ARCBALL_WEB_DIR", Path(__file__).resolve().parents[2] / "clients" / "web")
)

router = APIRouter(include_in_schema=False)
# The page's own modules and styles, at the top of its folder; not its dev tools
# (node_modules/, the linters' configuration).
_PAGE_FILE = re.compile(r"^[a-z][a-z0-9_-]*\.(js|css|png|svg)$")
_TOOLING = {"eslint.config.js"}


@router.get("/")
def index() -> FileResponse:
    """The page that records drags and renders them."""
    return FileResponse(WEB_DIR / "index.html", headers={"Cache-Control": "no-cache"})


@router.get("/web/{name}")
def page_file(name: str) -> FileResponse:
    """One of the page's modules or styles."""
    path = WEB_DIR / name
    if not _PAGE_FILE.match(name) or name in _TOOLING or not path.is_file():
        raise Problem(404, f"no page file {name!r}")
    return FileResponse(path, headers={"Cache-Control": "no-cache"})


def mount_web(app: FastAPI) -> None:
    """Serve the page at ``/`` and its files under ``/web``, when they are there."""
    if (WEB_DIR / "index.html").is_file():
        app.include_router(router)
