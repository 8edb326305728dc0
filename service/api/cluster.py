"""The embedded Dask cluster, started in a thread of its own.

``serve`` starts it as soon as it knows that it needs one, so that the worker processes start
(a Python each, about a second) while the service's own modules are still being imported.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future
from dataclasses import dataclass

from distributed import LocalCluster
from distributed.security import Security

__all__ = ["LocalWorkers", "start_local_cluster"]


@dataclass(frozen=True)
class LocalWorkers:
    """A started local cluster, and the temporary certificate its members hold."""

    cluster: LocalCluster
    security: Security


def start_local_cluster(workers: int) -> Future[LocalWorkers]:
    """A local cluster of ``workers`` processes, being started in a thread of its own."""
    started: Future[LocalWorkers] = Future()

    def start() -> None:
        try:
            started.set_result(_local_cluster(workers))
        except BaseException as exc:  # the caller's result() raises it
            started.set_exception(exc)

    threading.Thread(target=start, name="local-cluster", daemon=True).start()
    return started


def _local_cluster(workers: int) -> LocalWorkers:
    # Workers run whatever a client submits, so the embedded cluster admits only holders of
    # its temporary certificate: the service's process and its workers.
    security = Security.temporary()
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        protocol="tls://",
        host="127.0.0.1",
        security=security,
        dashboard_address=None,
        preload=["service.jobs.worker_setup"],
    )
    # Without a dashboard the scheduler still serves its HTTP routes (cluster state, a proxy
    # to the workers) on port 8787 of every interface: none is wanted here.
    cluster.scheduler.http_server.stop()
    return LocalWorkers(cluster, security)
