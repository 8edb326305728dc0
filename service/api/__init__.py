"""The HTTP API: FastAPI routes over the job store and runner. Calls the pipeline, never the reverse."""

from .app import create_app
from .settings import Limits, Settings

__all__ = ["Limits", "Settings", "create_app"]
