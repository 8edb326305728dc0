"""Service settings: where state lives, which cluster renders, how long jobs are kept, the limits."""

from __future__ import annotations

import socket
from dataclasses import dataclass, field
from pathlib import Path

from distributed.security import Security

from ..jobs.admission import Limits
from ..storage import StoreSpec

__all__ = ["ClusterTLS", "Limits", "Settings"]


@dataclass(frozen=True)
class ClusterTLS:
    """Certificates for an existing scheduler that requires TLS (``serve --tls-*``)."""

    ca_file: Path | None = None
    cert: Path | None = None
    key: Path | None = None

    def security(self) -> Security | None:
        if self.ca_file is None and self.cert is None:
            return None
        return Security(
            tls_ca_file=str(self.ca_file) if self.ca_file else None,
            tls_client_cert=str(self.cert) if self.cert else None,
            tls_client_key=str(self.key) if self.key else None,
            require_encryption=True,
        )


@dataclass(frozen=True)
class Settings:
    """How ``arcball-render serve`` runs.

    Attributes
    ----------
    data_dir : Path
        ``jobs.sqlite3`` unless ``database`` names a server; the store, unless ``store``
        names another; and this node's scratch (staging, the asset cache).
    database : str or None
        The job database: ``postgresql://USER@HOST:PORT/DB``, shared by every API node;
        None: ``data_dir/jobs.sqlite3``.
    node : str or None
        This node's name in the metrics and the logs; None: the host's name.
    store : str or None
        Where artifacts live: a folder or ``s3://bucket/prefix``; None: ``data_dir``. The
        store holds ``artifacts/`` (frames by content) and ``jobs/ID/`` (USD, keyframes,
        previews).
    s3_endpoint : str or None
        An S3-compatible endpoint; None: ``AWS_ENDPOINT_URL``, or AWS itself.
    s3_region : str or None
    scheduler : str or None
        An existing Dask scheduler (``tcp://HOST:8786``); None starts a local cluster.
    tls : ClusterTLS
        Certificates for ``scheduler``; the embedded cluster makes its own.
    workers : int
        Worker processes of the local cluster.
    retries : int
        Times a failed chunk is tried again.
    auth : bool
        Whether every route but ``/healthz``, the docs and the page needs a bearer token.
    cors_origins : tuple of str
        Origins allowed to call from a browser; none: CORS is off.
    allowed_hosts : tuple of str
        ``Host`` headers answered; none: any.
    webhook_hosts : tuple of str
        Hosts webhooks may be sent to, besides loopback ones.
    retention_days : float or None
        Finished jobs older than this are deleted (and the oldest go first when the store
        passes ``limits.max_store_bytes``); None keeps every job until it is deleted.
    limits : Limits
    """

    data_dir: Path = Path("data")
    database: str | None = None
    node: str | None = None
    store: str | None = None
    s3_endpoint: str | None = None
    s3_region: str | None = None
    scheduler: str | None = None
    tls: ClusterTLS = field(default_factory=ClusterTLS)
    workers: int = 2
    retries: int = 2
    auth: bool = False
    cors_origins: tuple[str, ...] = ()
    allowed_hosts: tuple[str, ...] = ()
    webhook_hosts: tuple[str, ...] = ()
    retention_days: float | None = None
    limits: Limits = field(default_factory=Limits)

    def node_name(self) -> str:
        return self.node or socket.gethostname()

    def database_spec(self) -> str | Path:
        return self.database or self.data_dir / "jobs.sqlite3"

    def store_spec(self) -> StoreSpec:
        return StoreSpec(self.store or str(self.data_dir), self.s3_endpoint, self.s3_region)
