"""A job survives the service: SIGKILLed at each step of a job's life, SIGTERMed mid-job, and
with bounded memory over 2 000 frames. Every job ends succeeded with each frame stored once."""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import pytest
from arcball_client import ArcballClient

from service.jobs.failpoints import ENV, FAILPOINTS

from .helpers import DRAG, Server, sse_events, submit_and_wait_for_frames, wait_for

TINY = {"width": 16, "height": 16, "spp": 1, "max_depth": 2}


def stored_files(data: Path) -> list[Path]:
    return [
        p for p in (data / "artifacts").rglob("*") if p.is_file() and not p.name.startswith(".")
    ]


def assert_complete(client: httpx.Client, data: Path, job_id: str, frames: int) -> None:
    """Succeeded, every frame done, each stored once, previews made."""
    job = wait_for(client, job_id, ("succeeded", "failed", "canceled"))
    assert job["status"] == "succeeded", client.get(f"/v1/jobs/{job_id}/log").text
    assert job["frames_done"] == job["frames_total"] == frames
    listed = client.get(f"/v1/jobs/{job_id}/frames").json()
    assert [f["status"] for f in listed] == ["done"] * frames
    assert all(f["attempts"] >= 1 for f in listed)
    database = sqlite3.connect(data / "jobs.sqlite3")
    digests = {d for row in database.execute("SELECT exr, png, thumb FROM frames") for d in row}
    database.close()
    assert sorted(p.name for p in stored_files(data)) == sorted(digests - {None})
    for name in ("contact-sheet.png", "preview.gif", "preview.mp4", "animation.usda"):
        assert client.get(f"/v1/jobs/{job_id}/{name}").status_code == 200, name


@pytest.mark.parametrize("point", FAILPOINTS)
def test_a_job_killed_at_any_step_resumes_and_succeeds(point: str, tmp_path: Path) -> None:
    data = tmp_path / "data"
    body = {"drag": DRAG, "scene": "die", "render": TINY}
    key = {"Idempotency-Key": f"killed-at-{point}"}
    doomed = Server(data, "--workers", "1", env={ENV: point}).start()
    first: str | None = None
    try:
        # The runner starts at once, so the server may die before it answers.
        with doomed.client() as client, contextlib.suppress(httpx.RemoteProtocolError):
            first = client.post("/v1/jobs", json=body, headers=key).json()["id"]
        assert doomed.process is not None
        assert doomed.process.wait(timeout=120) == -signal.SIGKILL  # it died at the point
    finally:
        doomed.stop(signal.SIGKILL)
    back = doomed.restarted()
    try:
        with back.client() as client:
            # Sent again, as a client does when the answer is lost: the same job, not a second.
            job = client.post("/v1/jobs", json=body, headers=key).json()
            assert first in (None, job["id"])
            assert [j["id"] for j in client.get("/v1/jobs").json()["items"]] == [job["id"]]
            assert_complete(client, data, job["id"], 22)
    finally:
        back.stop()


@pytest.mark.parametrize(
    "stop",
    [
        pytest.param(lambda pid: os.kill(pid, signal.SIGTERM), id="SIGTERM to the server"),
        pytest.param(lambda pid: os.killpg(pid, signal.SIGINT), id="Ctrl-C to its group"),
    ],
)
def test_a_stop_requeues_the_running_job_and_ends_event_streams(
    stop: Callable[[int], None], tmp_path: Path
) -> None:
    data = tmp_path / "data"
    server = Server(data, "--workers", "1").start()
    # Long enough to be mid-job when stopped, short enough to finish: the stop comes about
    # 0.7 s after the first frame, and 100 frames left it too little margin (their last 99
    # took 1.0 s, and a fast run of the suite finished them first); the last 399 take about 4 s.
    frames = {"first": 400, "second": 100}
    body = {"scene": "globe", "render": {**TINY, "width": 48}}
    events: list[tuple[int, str, dict[str, Any]]] = []
    try:
        with server.client() as client:
            job = submit_and_wait_for_frames(
                client, {**body, "turntable": {"frames": frames["first"]}}, 1
            )
            follower = threading.Thread(target=lambda: events.extend(sse_events(client, job["id"])))
            follower.start()
            waited: list[Any] = []  # the Python client rides out the restart
            waiter = threading.Thread(
                target=lambda: waited.append(ArcballClient(server.url).wait(job["id"]))
            )
            waiter.start()
            second = submit_and_wait_for_frames(  # a second job at once
                client, {**body, "turntable": {"frames": frames["second"]}}, 0
            )
            time.sleep(0.5)
            assert server.process is not None
            began = time.monotonic()
            stop(server.process.pid)
            assert server.process.wait(timeout=30) == 0
            stopped_in = time.monotonic() - began
            follower.join(timeout=10)
    finally:
        server.stop(signal.SIGKILL)
    assert stopped_in < 15, f"the service took {stopped_in:.1f} s to stop"
    assert events and events[-1][1] == "shutdown", events[-3:]
    database = sqlite3.connect(data / "jobs.sqlite3")
    status, done = database.execute(
        "SELECT status, frames_done FROM jobs WHERE id = ?", (job["id"],)
    ).fetchone()
    running = database.execute("SELECT COUNT(*) FROM frames WHERE status = 'running'").fetchone()
    database.close()
    assert status == "queued" and done >= 1 and running == (0,)
    back = server.restarted()
    try:
        with back.client() as client:
            resumed = sse_events(client, job["id"], last_event_id=events[-1][0])
            assert resumed[-1][2]["status"] == "succeeded"
            # Both ended first: each check holds the whole store to what the frames name,
            # and a job still rendering has files stored that it has not recorded yet.
            for either in (job, second):
                wait_for(client, either["id"], ("succeeded", "failed", "canceled"))
            assert_complete(client, data, job["id"], frames["first"])
            assert_complete(client, data, second["id"], frames["second"])
            waiter.join(timeout=60)
            assert waited and waited[0].status == "succeeded"
    finally:
        back.stop()


#: The server's RSS bound over 2 000-frame jobs (measured: ~250 MiB idle, ~480 MiB after the
#: first such job, +3 MiB over the second: Dask's and the allocator's pools fill once).
RSS_BOUND = 640 * 2**20
#: What a second 2 000-frame job may add: nothing grows with the frames.
SECOND_JOB_GROWTH = 32 * 2**20


@pytest.mark.slow  # two 2 000-frame jobs: `make test-all` runs it
def test_memory_stays_bounded_over_2000_frame_jobs(tmp_path: Path) -> None:
    """The server's own RSS (workers apart) over two 2 000-frame jobs, previews included."""
    server = Server(tmp_path / "data", "--workers", "2").start()
    body = {"turntable": {"frames": 2000}, "scene": "gnomon", "render": {**TINY, "width": 8}}
    peaks = []
    try:
        with server.client() as client:
            for _ in range(2):
                job = client.post("/v1/jobs", json=body).json()
                peak, deadline = server.rss_bytes(), time.monotonic() + 600
                while (current := client.get(f"/v1/jobs/{job['id']}").json())[
                    "status"
                ] != "succeeded":
                    assert (
                        current["status"] in ("queued", "running") and time.monotonic() < deadline
                    )
                    peak = max(peak, server.rss_bytes())
                    time.sleep(0.2)
                assert current["frames_done"] == 2000
                assert client.get(f"/v1/jobs/{job['id']}/contact-sheet.png").status_code == 200
                peaks.append(max(peak, server.rss_bytes()))
    finally:
        server.stop()
    print(f"server RSS peaks: {[round(p / 2**20) for p in peaks]} MiB")
    assert max(peaks) < RSS_BOUND
    assert peaks[1] - peaks[0] < SECOND_JOB_GROWTH
