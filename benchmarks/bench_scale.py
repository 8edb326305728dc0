"""Scale-out, measured on this machine: many small jobs at once, more workers, the S3 store.

(a) A batch of 48 one-frame turntables against one 48-frame turntable of the same cost, on
    the default local cluster (2 workers): the batch's wall time as a ratio of the job's
    (the goal: at most 1.25).
(b) One worker against two on the 48-frame job: the speed-up. Then, with ``render_chunk``
    called directly on one worker, a frame's time and a chunk's fixed cost (fetching the
    inputs, opening and translating the stage: a new job's first chunk, and a later chunk
    of the same job), and the server's cost per frame recorded; from them the modelled
    throughput on 8, 32 and 128 workers under ``jobs/chunks.py``'s rule.
(c) The 48-frame job with the store in the local folder against the same on an S3 server
    (moto on 127.0.0.1), as a ratio.

Run: ``make bench`` or ``python -m benchmarks.bench_scale [--size 128 --spp 32]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

from service.jobs.chunks import chunk_frames, frame_seconds
from tests.helpers import S3Server, Server, wait_for

FRAMES = 48


def render(size: int, spp: int) -> dict[str, int]:
    return {"width": size, "height": size, "spp": spp, "max_depth": 4}


def run_jobs(server: Server, bodies: list[dict[str, Any]]) -> float:
    """Seconds from the first submission until every job has succeeded."""
    with httpx.Client(base_url=server.url, timeout=60) as client:
        began = time.perf_counter()
        ids = []
        for body in bodies:
            created = client.post("/v1/jobs", json=body)
            assert created.status_code == 202, created.text
            ids.append(created.json()["id"])
        for job_id in ids:
            job = wait_for(client, job_id, ("succeeded", "failed"), timeout=1800)
            assert job["status"] == "succeeded", job
        return time.perf_counter() - began


def timed_server(folder: Path, bodies: list[dict[str, Any]], *args: str, **env: str) -> float:
    """Warm a fresh server up with one frame, then time the jobs; best of two."""
    folder.mkdir(parents=True)
    server = Server(folder / "data", *args, env=env or None).start()
    try:
        warm = {**bodies[0], "turntable": {"frames": 2}}
        run_jobs(server, [warm])
        return min(run_jobs(server, bodies) for _ in range(2))
    finally:
        server.stop()


def chunk_costs(size: int, spp: int, store_url: str | None = None) -> dict[str, float]:
    """A frame's time and a chunk's fixed cost on one worker, by calling ``render_chunk``
    (with the store in a temporary folder, or at ``store_url``)."""
    from dataclasses import asdict

    from distributed import Client, LocalCluster

    from service.jobs.artifacts import JobArtifacts
    from service.jobs.tasks import render_chunk
    from service.motion import turntable_animation
    from service.render import RenderOptions
    from service.storage import open_store
    from service.usd import resolve_scene, write_animation

    root = Path(tempfile.mkdtemp(prefix="bench-scale-chunks-"))
    artifacts = JobArtifacts(open_store(store_url or str(root / "store")))
    options = RenderOptions(**render(size, spp), png=True)
    payload = {**asdict(options), "aovs": []}
    jobs = []
    for i in range(6):
        folder = root / f"job{i}"
        animation = turntable_animation(frames=FRAMES, axis=(0, 1, 0), degrees=360 + i, fps=24)
        write_animation(animation, resolve_scene("knot"), folder / "animation.usda")
        artifacts.publish(f"job{i}", folder)
        jobs.append(artifacts.inputs(f"job{i}"))
    with (
        LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):

        def chunk(job: int, frames: list[int]) -> float:
            began = time.perf_counter()
            client.submit(
                render_chunk, f"job{job}", jobs[job], frames, payload, artifacts.store.spec,
                pure=False,
            ).result()  # fmt: skip
            return time.perf_counter() - began

        chunk(0, [0])  # imports, the JIT's first kernels
        one_new = statistics.median(chunk(j, [1]) for j in (1, 2, 3))
        eight_new = statistics.median(chunk(j, list(range(2, 10))) for j in (4, 5))
        one_same = statistics.median(chunk(1, [10 + k]) for k in range(3))
    frame = (eight_new - one_new) / 7
    return {"frame": frame, "new_job": one_new - frame, "same_job": one_same - frame}


def recording_cost() -> float:
    """The server's seconds per frame recorded (one SQLite transaction and its event)."""
    from service.jobs.models import JobKind
    from service.jobs.store import JobStore, StoredFrame

    store = JobStore(
        Path(tempfile.mkdtemp(prefix="bench-scale-db-")) / "jobs.sqlite3", size_of=lambda digest: 0
    )
    job, _ = store.create({}, JobKind.turntable, "knot", 50, None, "bench", 2000)
    store.prepare(job.id, 2000)
    began = time.perf_counter()
    for i in range(2000):
        digest = f"{i:064x}"
        store.frame_done(job.id, StoredFrame(i, digest, None, None, {digest: 1000}))
    store.close()
    return (time.perf_counter() - began) / 2000


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--spp", type=int, default=32)
    args = parser.parse_args()
    settings = render(args.size, args.spp)
    root = Path(tempfile.mkdtemp(prefix="bench-scale-"))
    one_job = [{"turntable": {"frames": FRAMES}, "scene": "knot", "render": settings}]
    # One-frame turntables: each frame of the same cost as one of the job's.
    batch = [{**one_job[0], "turntable": {"frames": 1}} for _ in range(FRAMES)]
    print(f"frames {args.size}x{args.size}, {args.spp} spp, knot; {FRAMES} frames")

    job_s = timed_server(root / "a-job", one_job, "--workers", "2")
    batch_s = timed_server(root / "a-batch", batch, "--workers", "2")
    print(f"(a) one {FRAMES}-frame job {job_s:.2f} s; {FRAMES} one-frame jobs {batch_s:.2f} s")
    print(f"    batch / job = {batch_s / job_s:.2f} (goal <= 1.25)")

    one_s = timed_server(root / "b-one", one_job, "--workers", "1")
    print(f"(b) 1 worker {one_s:.2f} s, 2 workers {job_s:.2f} s: speed-up {one_s / job_s:.2f}x")
    costs = chunk_costs(args.size, args.spp)
    record = recording_cost()
    print(
        f"    frame {costs['frame'] * 1e3:.0f} ms; chunk overhead {costs['new_job'] * 1e3:.0f} ms "
        f"(a new job's first chunk), {costs['same_job'] * 1e3:.0f} ms (a later chunk); "
        f"server {record * 1e3:.2f} ms per frame recorded"
    )
    from service.render import RenderOptions

    estimate = frame_seconds(RenderOptions(**settings))
    print(f"    chunks.frame_seconds estimates {estimate * 1e3:.0f} ms a frame")
    print(
        f"    the server's recording saturates at about {costs['frame'] / record:.0f} workers "
        "rendering such frames"
    )
    for workers in (8, 32, 128):
        frames = 2000
        size = chunk_frames(frames, workers, costs["frame"])
        per_frame = costs["frame"] + costs["same_job"] / size
        cluster_rate = workers / per_frame
        rate = min(cluster_rate, 1 / record)
        print(
            f"    model, {workers:3d} workers, a {frames}-frame job: chunks of {size}, "
            f"{rate:.0f} frames/s ({rate / workers * per_frame:.0%} of the workers' "
            f"{cluster_rate:.0f}; the server records at most {1 / record:.0f})"
        )

    with S3Server(root) as s3:
        s3_s = timed_server(
            root / "c-s3", one_job, "--workers", "2", "--store", f"s3://{s3.bucket}/bench", **s3.env
        )
        os.environ.update(s3.env)
        s3_costs = chunk_costs(args.size, args.spp, f"s3://{s3.bucket}/chunks")
    print(f"(c) local store {job_s:.2f} s, S3 (moto) {s3_s:.2f} s: ratio {s3_s / job_s:.2f}")
    print(
        f"    S3 chunk overhead {s3_costs['new_job'] * 1e3:.0f} ms (a new job's first chunk), "
        f"{s3_costs['same_job'] * 1e3:.0f} ms (a later chunk)"
    )


if __name__ == "__main__":
    main()
