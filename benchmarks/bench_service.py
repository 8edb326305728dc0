"""The service over loopback: keyframes latency and throughput, and time to a job's first frame.

Starts ``arcball-render serve`` (a local Dask cluster) on a free 127.0.0.1 port, then:
  - ``POST /v1/keyframes`` with a 2 000-sample drag: p50/p99 latency one request at a time,
    and throughput with 16 requests in flight (target p50 ≤ 10 ms);
  - a tiny turntable job: submit → first frame rendered, against the CLI rendering the same
    job in a fresh process (target: within 1 s of it).
Run: ``make bench`` or ``python -m benchmarks.bench_service``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import numpy as np

from tests.helpers import Server

ROOT = Path(__file__).parents[1]
RENDER = {"width": 64, "height": 64, "spp": 4, "max_depth": 3}


def drag(samples: int) -> dict[str, object]:
    t = np.arange(samples) / 120.0
    x = 400 + 200 * np.sin(0.8 * t)
    y = 300 + 150 * np.sin(1.3 * t + 0.4)
    points = np.round(np.column_stack([t, x, y]), 3).tolist()
    return {"viewport": {"width": 800, "height": 600}, "strokes": [{"samples": points}]}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--requests", type=int, default=200)
    parser.add_argument("--concurrency", type=int, default=16)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-service-"))
    server = Server(work / "data", "--workers", "2").start()
    url = server.url
    try:
        with httpx.Client(base_url=url, timeout=60) as client:
            body = json.dumps(drag(2000)).encode()
            headers = {"content-type": "application/json"}
            assert client.post("/v1/keyframes", content=body, headers=headers).status_code == 200

            latencies = []
            for _ in range(args.requests):
                start = time.perf_counter()
                client.post("/v1/keyframes", content=body, headers=headers).raise_for_status()
                latencies.append(time.perf_counter() - start)
            p50, p99 = np.percentile(latencies, [50, 99]) * 1e3

            def one(_: int) -> None:
                with httpx.Client(base_url=url, timeout=60) as own:
                    own.post("/v1/keyframes", content=body, headers=headers).raise_for_status()

            start = time.perf_counter()
            with ThreadPoolExecutor(args.concurrency) as pool:
                list(pool.map(one, range(args.requests)))
            throughput = args.requests / (time.perf_counter() - start)

            start = time.perf_counter()
            job = client.post(
                "/v1/jobs", json={"turntable": {"frames": 4}, "scene": "die", "render": RENDER}
            ).json()
            with client.stream("GET", f"/v1/jobs/{job['id']}/events", timeout=None) as events:
                for line in events.iter_lines():
                    if line.startswith("event: progress"):
                        break
            first_frame = time.perf_counter() - start

        start = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "service",
                "turntable",
                "--scene",
                "die",
                "--frames",
                "4",
                "-o",
                str(work / "cli"),
                "--frames",
                "4",
                "--width",
                "64",
                "--height",
                "64",
                "--spp",
                "4",
                "--max-depth",
                "3",
            ],
            cwd=ROOT,
            check=True,
            capture_output=True,
        )
        cli = time.perf_counter() - start
    finally:
        server.stop()
    print(
        f"POST /v1/keyframes, 2000-sample drag: p50 {p50:.1f} ms, p99 {p99:.1f} ms one at a time (target p50 <= 10 ms)"
    )
    print(f"  {throughput:.0f} requests/s with {args.concurrency} in flight")
    print(
        f"tiny job (4 frames, 64², 4 spp): submit → first frame {first_frame:.2f} s; the CLI renders all of it in {cli:.2f} s"
    )
    print(
        f"  the service's first frame comes {first_frame - cli:+.2f} s after the CLI's whole run (target <= +1 s)"
    )


if __name__ == "__main__":
    main()
