"""The service under load: many tiny jobs submitted at once, nothing lost, nothing stuck.

Two deployments in the same run, each with the default limits (100 jobs may wait) and two
one-thread workers: one node on SQLite (``serve --workers 2``, the baseline), and two nodes
on one PostgreSQL database sharing an external Dask cluster and a store, the requests dealt
between them in turn. Each gets ``--jobs`` one-frame turntables from ``--concurrency``
threads while other threads read the jobs back. Reports what was accepted and refused (by
status), then waits for the queue to drain and reports what was lost (accepted but unknown
or without its frame: must be 0) and stuck (not finished by the deadline: must be 0), the
drain time, and the p50/p99 of ``POST /v1/jobs`` and ``GET /v1/jobs/{id}`` under load as
ratios of the same requests' latency on the idle deployment, measured first; then the two
nodes' p99 as a ratio of the one node's.
Run: ``make bench`` or ``python -m benchmarks.bench_load``.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import itertools
import shutil
import tempfile
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import httpx
import numpy as np

from tests.helpers import DaskCluster, Server, wait_for_workers
from tests.postgres import PostgresServer

TINY = {"turntable": {"frames": 1}, "scene": "die", "render": {"width": 8, "height": 8, "spp": 1}}


def percentiles(seconds: list[float]) -> tuple[float, float]:
    p50, p99 = np.percentile(seconds, [50, 99]) * 1e3
    return float(p50), float(p99)


@dataclass
class Load:
    """What one deployment answered under load."""

    accepted: int
    refused: dict[int, int]
    lost: int
    stuck: int
    submitted_s: float
    drained_s: float
    post: tuple[float, float]  # p50, p99 in ms
    get: tuple[float, float]
    idle_post: float  # p50 in ms
    idle_get: float

    def report(self, name: str, jobs: int, concurrency: int) -> None:
        print(
            f"{name}: {jobs} one-frame jobs from {concurrency} threads, submitted in {self.submitted_s:.1f} s"
        )
        print(f"  accepted {self.accepted}, refused {self.refused or 0}")
        print(f"  lost {self.lost} (must be 0), stuck {self.stuck} (must be 0)")
        print(f"  drained in {self.drained_s:.1f} s ({self.accepted / self.drained_s:.1f} jobs/s)")
        for what, (p50, p99), idle in (
            ("POST /v1/jobs     ", self.post, self.idle_post),
            ("GET /v1/jobs/{id} ", self.get, self.idle_get),
        ):
            print(
                f"  {what} p50 {p50:6.1f} ms  p99 {p99:6.1f} ms  (p50 {p50 / idle:.1f}× idle {idle:.1f} ms)"
            )


def measure(urls: list[str], jobs: int, concurrency: int, drain_timeout: float) -> Load:
    """The idle baseline, then the load, on the nodes at ``urls`` (each request to the next)."""
    local = threading.local()
    turn = itertools.cycle(urls)

    def timed(method: str, url: str, **kwargs: object) -> tuple[httpx.Response, float]:
        if not hasattr(local, "clients"):
            local.clients = {u: httpx.Client(base_url=u, timeout=60) for u in urls}
        began = time.perf_counter()
        response = local.clients[next(turn)].request(method, url, **kwargs)  # type: ignore[arg-type]
        return response, time.perf_counter() - began

    idle_post, idle_get = [], []
    for _ in range(20):
        response, seconds = timed("POST", "/v1/jobs", json=TINY)
        idle_post.append(seconds)
        idle_get.append(timed("GET", f"/v1/jobs/{response.json()['id']}")[1])
    deadline = time.monotonic() + drain_timeout
    while timed("GET", "/v1/jobs", params={"status": "queued"})[0].json()["total"]:
        assert time.monotonic() < deadline, "the baseline jobs did not drain"
        time.sleep(0.2)

    accepted: list[str] = []
    refused: collections.Counter[int] = collections.Counter()
    post_seconds: list[float] = []
    get_seconds: list[float] = []
    lock = threading.Lock()

    def submit(_: int) -> None:
        response, seconds = timed("POST", "/v1/jobs", json=TINY)
        with lock:
            post_seconds.append(seconds)
            if response.status_code == 202:
                accepted.append(response.json()["id"])
            else:
                refused[response.status_code] += 1
        if response.status_code == 202:
            seconds = timed("GET", f"/v1/jobs/{response.json()['id']}")[1]
            with lock:
                get_seconds.append(seconds)

    began = time.perf_counter()
    with ThreadPoolExecutor(concurrency) as pool:
        list(pool.map(submit, range(jobs)))
    submitted_in = time.perf_counter() - began

    pending = set(accepted)
    lost: list[str] = []
    while pending and time.monotonic() < deadline:
        for job_id in list(pending):
            response = timed("GET", f"/v1/jobs/{job_id}")[0]
            if response.status_code != 200:
                lost.append(job_id)
                pending.discard(job_id)
            elif response.json()["status"] in ("succeeded", "failed", "canceled"):
                job = response.json()
                if job["status"] != "succeeded" or job["frames_done"] != 1:
                    lost.append(job_id)
                pending.discard(job_id)
        time.sleep(0.2)
    return Load(
        len(accepted),
        dict(refused),
        len(lost),
        len(pending),
        submitted_in,
        time.perf_counter() - began,
        percentiles(post_seconds),
        percentiles(get_seconds),
        percentiles(idle_post)[0],
        percentiles(idle_get)[0],
    )


@contextlib.contextmanager
def one_sqlite_node(root: Path) -> Iterator[list[str]]:
    server = Server(root / "sqlite" / "data", "--workers", "2")
    (root / "sqlite").mkdir()
    server.start()
    try:
        yield [server.url]
    finally:
        server.stop()


@contextlib.contextmanager
def two_postgres_nodes(root: Path) -> Iterator[list[str]]:
    folder = Path(tempfile.mkdtemp(prefix="arcball-pg-"))  # the postgres user's to enter
    database = PostgresServer(folder)
    try:
        with database.running(), DaskCluster(root / "cluster", workers=2) as cluster:
            url = database.fresh()
            shared = [
                "--database",
                url,
                "--scheduler",
                cluster.address,
                "--store",
                str(root / "store"),
            ]
            nodes = [Server(root / n / "data", *shared, "--node", n) for n in ("a", "b")]
            for node in nodes:
                node.data_dir.parent.mkdir()
                node.start()
            try:
                with nodes[0].client() as client:
                    wait_for_workers(client, 2)
                yield [node.url for node in nodes]
            finally:
                for node in nodes:
                    node.stop()
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--jobs", type=int, default=500)
    parser.add_argument("--concurrency", type=int, default=32)
    parser.add_argument("--drain-timeout", type=float, default=600.0)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench-load-"))
    loads = {}
    for name, deployment in (
        ("one node on SQLite", one_sqlite_node),
        ("two nodes on PostgreSQL", two_postgres_nodes),
    ):
        with deployment(root) as urls:
            loads[name] = measure(urls, args.jobs, args.concurrency, args.drain_timeout)
        loads[name].report(name, args.jobs, args.concurrency)
    one, two = loads.values()
    print(
        f"two nodes' POST p99 / one node's: {two.post[1] / one.post[1]:.2f} (goal: at most 0.33); "
        f"jobs/s {two.accepted / two.drained_s:.1f} against {one.accepted / one.drained_s:.1f}"
    )
    if any(load.lost or load.stuck for load in loads.values()):
        raise SystemExit("jobs were lost or stuck")


if __name__ == "__main__":
    main()
