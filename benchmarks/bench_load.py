"""The service under load: many tiny jobs submitted at once, nothing lost, nothing stuck.

Starts ``arcball-render serve`` (a local Dask cluster, the default limits: 100 jobs may wait)
on a free 127.0.0.1 port, then submits ``--jobs`` one-frame turntables from ``--concurrency``
threads while other threads read the jobs back. Reports what was accepted and refused (by
status), then waits for the queue to drain and reports what was lost (accepted but unknown
or without its frame: must be 0) and stuck (not finished by the deadline: must be 0), the
drain time, and the p50/p99 of ``POST /v1/jobs`` and ``GET /v1/jobs/{id}`` under load as
ratios of the same requests' latency on the idle server, measured first in the same run.
Run: ``make bench`` or ``python -m benchmarks.bench_load``.
"""

from __future__ import annotations

import argparse
import collections
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import numpy as np

from tests.helpers import Server

TINY = {"turntable": {"frames": 1}, "scene": "die", "render": {"width": 8, "height": 8, "spp": 1}}


def percentiles(seconds: list[float]) -> tuple[float, float]:
    p50, p99 = np.percentile(seconds, [50, 99]) * 1e3
    return float(p50), float(p99)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--jobs", type=int, default=500)
    parser.add_argument("--concurrency", type=int, default=32)
    parser.add_argument("--drain-timeout", type=float, default=600.0)
    args = parser.parse_args()
    server = Server(Path(tempfile.mkdtemp(prefix="bench-load-")) / "data", "--workers", "2")
    server.start()
    local = threading.local()

    def client() -> httpx.Client:
        if not hasattr(local, "client"):
            local.client = httpx.Client(base_url=server.url, timeout=60)
        return local.client

    def timed(method: str, url: str, **kwargs: object) -> tuple[httpx.Response, float]:
        began = time.perf_counter()
        response = client().request(method, url, **kwargs)  # type: ignore[arg-type]
        return response, time.perf_counter() - began

    try:
        # The baseline: the same requests on the idle server, one at a time.
        idle_post, idle_get = [], []
        for _ in range(20):
            response, seconds = timed("POST", "/v1/jobs", json=TINY)
            idle_post.append(seconds)
            idle_get.append(timed("GET", f"/v1/jobs/{response.json()['id']}")[1])
        deadline = time.monotonic() + args.drain_timeout
        while client().get("/v1/jobs", params={"status": "queued"}).json()["total"]:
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
        with ThreadPoolExecutor(args.concurrency) as pool:
            list(pool.map(submit, range(args.jobs)))
        submitted_in = time.perf_counter() - began

        pending = set(accepted)
        lost: list[str] = []
        while pending and time.monotonic() < deadline:
            for job_id in list(pending):
                response = client().get(f"/v1/jobs/{job_id}")
                if response.status_code != 200:
                    lost.append(job_id)
                    pending.discard(job_id)
                elif response.json()["status"] in ("succeeded", "failed", "canceled"):
                    job = response.json()
                    if job["status"] != "succeeded" or job["frames_done"] != 1:
                        lost.append(job_id)
                    pending.discard(job_id)
            time.sleep(0.2)
        drained_in = time.perf_counter() - began
    finally:
        server.stop()

    post50, post99 = percentiles(post_seconds)
    get50, get99 = percentiles(get_seconds)
    idle_post50, _ = percentiles(idle_post)
    idle_get50, _ = percentiles(idle_get)
    print(
        f"{args.jobs} one-frame jobs from {args.concurrency} threads, submitted in {submitted_in:.1f} s"
    )
    print(f"  accepted {len(accepted)}, refused {dict(refused) or 0}")
    print(f"  lost {len(lost)} (must be 0), stuck {len(pending)} (must be 0)")
    print(f"  drained in {drained_in:.1f} s ({len(accepted) / drained_in:.1f} jobs/s)")
    print(
        f"  POST /v1/jobs      p50 {post50:6.1f} ms  p99 {post99:6.1f} ms  "
        f"(p50 {post50 / idle_post50:.1f}× idle {idle_post50:.1f} ms)"
    )
    print(
        f"  GET /v1/jobs/{{id}}  p50 {get50:6.1f} ms  p99 {get99:6.1f} ms  "
        f"(p50 {get50 / idle_get50:.1f}× idle {idle_get50:.1f} ms)"
    )
    if lost or pending:
        raise SystemExit("jobs were lost or stuck")


if __name__ == "__main__":
    main()
