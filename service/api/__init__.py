"""The HTTP API: FastAPI routes over the job store and runner. Calls the pipeline, never the reverse."""

from .app import begin_stop, create_app
from .settings import ClusterTLS, Limits, Settings

__all__ = ["ClusterTLS", "Limits", "Settings", "begin_stop", "create_app"]
