"""The HTTP API: FastAPI routes over the job store and runner. Calls the pipeline, never the reverse.

Each name below is imported from its module when first used, so that ``serve`` can start the
local cluster (:mod:`.cluster`) before it imports the application and everything it runs.
"""

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

if TYPE_CHECKING:
    from .app import begin_stop, create_app
    from .settings import ClusterTLS, Limits, Settings

__all__ = ["ClusterTLS", "Limits", "Settings", "begin_stop", "create_app"]

__getattr__ = lazy_exports(
    __name__,
    {
        **dict.fromkeys(["ClusterTLS", "Limits", "Settings"], "settings"),
        **dict.fromkeys(["begin_stop", "create_app"], "app"),
    },
)
