"""Scale-out on one machine: the service on an S3 server (moto) with an external Dask cluster
whose workers see nothing of the server's disk; several jobs at once, priority and fair share.
"""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from service.jobs import chunks
from service.jobs.models import RenderSettings

from .helpers import (
    DRAG,
    ROOT,
    DaskCluster,
    S3Server,
    Server,
    submit_and_wait_for_frames,
    wait_for,
    wait_for_workers,
)

TINY = {"width": 24, "height": 24, "spp": 1, "max_depth": 2}


def test_the_chunk_rule() -> None:
    import doctest

    assert doctest.testmod(chunks).failed == 0
    for frames in (1, 7, 48, 2000):
        for slots in (1, 2, 8, 128):
            for seconds in (0.001, 0.05, 0.5, 3.0):
                size = chunks.chunk_frames(frames, slots, seconds)
                assert 1 <= size <= frames
                assert size == 1 or size * seconds <= chunks.MAX_CHUNK_S  # progress shows
                if size < frames and (size + 1) * seconds <= chunks.MAX_CHUNK_S:
                    share = chunks.CHUNK_OVERHEAD_S / (chunks.CHUNK_OVERHEAD_S + size * seconds)
                    assert share <= chunks.MAX_OVERHEAD + 1e-9  # the fixed cost paid off
                if seconds >= 9 * chunks.CHUNK_OVERHEAD_S:  # slow frames spread out
                    assert -(-frames // size) >= min(frames, slots * chunks.CHUNKS_PER_SLOT) / 2
    default = chunks.frame_seconds(RenderSettings().options())
    assert 0.5 < default < 10.0
    assert chunks.chunk_frames(48, 2, default) == 1  # the default frame: one per chunk


def test_a_jobs_waiting_chunks_are_cut_again_at_the_frame_time_measured() -> None:
    from collections import deque

    from service.jobs.running import Chunk, RunningJob, cut_chunks

    sheet = Chunk([0, 1, 2], comparison=True)
    waiting = deque([*cut_chunks(list(range(48, 300)), 48), sheet])
    running = RunningJob(None, None, None, {}, waiting)  # type: ignore[arg-type]
    running.replan([0.33, 0.35], slots=2)  # estimated at 0.04 s a frame, measured at 0.35
    finals = [chunk for chunk in running.waiting if not chunk.comparison]
    assert [f for chunk in finals for f in chunk.frames] == list(range(48, 300))  # in order
    assert max(len(chunk.frames) for chunk in finals) == 5  # 2 s of work: MAX_CHUNK_S
    assert running.waiting[-1] is sheet  # the comparison sheet stays last
    running.replan([], slots=2)  # nothing measured: nothing changes
    assert len(running.waiting) == len(finals) + 1
    running.replan([0.001], slots=2)  # tiny frames: fewer, larger chunks again
    assert len(running.waiting) == 1 + -(-252 // 63)  # a quarter of the frames each


def test_a_worker_keeps_the_scene_it_translated_last_and_lets_the_others_go(
    tmp_path: Path,
) -> None:
    """Each call through a Mitsuba pointer traces every instance the process holds, so a
    scene left alive would slow every later job's frames on that worker."""
    import gc
    import weakref

    from service.jobs import tasks
    from service.motion import turntable_animation
    from service.render import RenderOptions
    from service.usd import resolve_scene, write_animation

    options = RenderOptions(width=8, height=8, spp=1, max_depth=2)
    paths = []
    for name in ("die", "gnomon"):
        written = write_animation(
            turntable_animation(frames=2), resolve_scene(name), tmp_path / name / "animation.usda"
        )
        paths.append(str(written.path))
    first = weakref.ref(tasks._renderer(paths[0], options)[1])
    assert tasks._renderer(paths[0], options)[1] is first()  # the next chunk of its job
    second = tasks._renderer(paths[1], options)[1]
    gc.collect()
    assert first() is None and [r for _, r in tasks._RENDERERS.values()] == [second]
    assert second.render(1)[..., 3].max() > 0  # it still renders


# A worker's warm-up and its first chunk, begun at once in a fresh process that has imported
# only what a Dask worker has when it starts.
RACE = """
import sys, threading
import distributed
start = threading.Barrier(2)
errors = []

def warm_up():
    start.wait()
    from service.jobs import worker_setup
    worker_setup._warm_up()

def chunk():
    start.wait()
    try:
        from service.jobs import tasks
        from service.render.options import RenderOptions
        tasks.load_renderer()
        options = RenderOptions(width=8, height=8, spp=1, max_depth=2)
        assert tasks._renderer(sys.argv[1], options)[1].render(1)[..., 3].max() > 0
    except Exception as error:
        errors.append(repr(error))

threads = [threading.Thread(target=warm_up), threading.Thread(target=chunk)]
[thread.start() for thread in threads]
[thread.join() for thread in threads]
sys.exit("; ".join(errors) or None)
"""


def test_a_chunk_that_comes_during_the_warm_up_waits_for_its_imports(tmp_path: Path) -> None:
    """Mitsuba's and USD's first imports are not safe in two threads at once: a thread could
    be left with a module half made ("module 'pxr.Sdf' has no attribute 'Layer'")."""
    from service.motion import turntable_animation
    from service.usd import resolve_scene, write_animation

    usd = write_animation(turntable_animation(frames=2), resolve_scene("die"), tmp_path / "a.usda")
    for _ in range(2):
        done = subprocess.run(
            [sys.executable, "-c", RACE, str(usd.path)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert done.returncode == 0, done.stderr[-2000:]


@pytest.fixture(scope="module")
def farm(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[tuple[Server, S3Server, DaskCluster]]:
    """The server on ``s3://arcball/farm`` and two workers in folders of their own."""
    root = tmp_path_factory.mktemp("farm")
    # The workers get the store's credentials and nothing else of the server's.
    with S3Server(root) as s3, DaskCluster(root / "cluster", workers=2, env=s3.env) as cluster:
        server = Server(
            root / "server" / "data",
            "--scheduler",
            cluster.address,
            "--store",
            f"s3://{s3.bucket}/farm",
            env=s3.env,
        )
        (root / "server").mkdir()
        server.start()
        try:
            with server.client() as client:
                wait_for_workers(client, 2)
            yield server, s3, cluster
        finally:
            server.stop()


def stored_frames(s3: S3Server) -> list[str]:
    return [k.rsplit("/", 1)[1] for k in s3.keys("farm/artifacts")]


def referenced(frames: list[dict[str, Any]]) -> set[str]:
    return {f[name] for f in frames for name in ("exr", "png") if f[name]}


def test_drag_turntable_and_batch_jobs_render_into_the_bucket(
    farm: tuple[Server, S3Server, DaskCluster], tmp_path: Path
) -> None:
    server, s3, cluster = farm
    with server.client() as client:
        drag = client.post("/v1/jobs", json={"drag": DRAG, "scene": "die", "render": TINY})
        turntable = client.post(
            "/v1/jobs", json={"turntable": {"frames": 6}, "scene": "globe", "render": TINY}
        )
        batch = client.post(
            "/v1/batches",
            json={"scenes": ["knot", "gnomon"], "turntable": {"frames": 3}, "renders": [TINY]},
        )
        assert {drag.status_code, turntable.status_code, batch.status_code} == {202}
        ids = [drag.json()["id"], turntable.json()["id"]]
        ids += [j["id"] for j in batch.json()["jobs"]]
        for job_id in ids:
            done = wait_for(client, job_id, ("succeeded", "failed"))
            assert done["status"] == "succeeded", client.get(f"/v1/jobs/{job_id}/log").text

        job_id = ids[0]
        frames = client.get(f"/v1/jobs/{job_id}/frames").json()
        exr = client.get(frames[5]["links"]["exr"])
        assert exr.status_code == 200 and exr.content[:4] == b"\x76\x2f\x31\x01"
        assert exr.headers["etag"] == f'"{frames[5]["exr"]}"'
        part = client.get(frames[5]["links"]["exr"], headers={"Range": "bytes=2-5"})
        assert part.status_code == 206 and part.content == exr.content[2:6]
        assert part.headers["content-range"] == f"bytes 2-5/{len(exr.content)}"
        unchanged = client.get(
            frames[5]["links"]["exr"], headers={"If-None-Match": exr.headers["etag"]}
        )
        assert unchanged.status_code == 304
        past = client.get(frames[5]["links"]["exr"], headers={"Range": "bytes=99999999-"})
        assert (
            past.status_code == 416 and past.headers["content-type"] == "application/problem+json"
        )

        moved = client.get(f"{frames[5]['links']['exr']}?redirect=1")
        assert moved.status_code == 307 and moved.headers["location"].startswith(s3.endpoint)
        assert httpx.get(moved.headers["location"]).content == exr.content

        for name in ("animation.usda", "keyframes.json", "contact-sheet.png", "preview.gif"):
            got = client.get(f"/v1/jobs/{job_id}/{name}")
            assert got.status_code == 200 and len(got.content) > 0, name
        archive = zipfile.ZipFile(io.BytesIO(client.get(f"/v1/jobs/{job_id}/frames.zip").content))
        names = set(archive.namelist())
        assert {"animation.usda", "keyframes.json", "scenes/die/die.usda"} <= names
        assert sum(n.startswith("frames/") for n in names) == len(frames)
        assert archive.read("frames/frame.0005.exr") == exr.content

    # Everything is in the bucket; the server's folder holds its database alone.
    local = {p.name for p in server.data_dir.iterdir()}
    assert "artifacts" not in local and "jobs" not in local
    assert set(referenced(frames)) <= set(stored_frames(s3))
    assert s3.keys(f"farm/jobs/{job_id}/scenes")
    cached = list(cluster.folder.glob("w*/local/**/arcball-inputs/*/animation.usda"))
    assert cached  # workers fetched the inputs into caches of their own


def test_a_worker_killed_mid_job_changes_nothing_a_user_sees(
    farm: tuple[Server, S3Server, DaskCluster],
) -> None:
    server, s3, cluster = farm
    with server.client() as client:
        body = {
            "turntable": {"frames": 48},
            "scene": "knot",
            "render": {**TINY, "width": 64, "height": 64, "spp": 64},
        }
        job = submit_and_wait_for_frames(client, body, 2)
        other = client.post("/v1/jobs", json={**body, "scene": "die"}).json()  # two at once
        victim = cluster.workers[0]
        os.killpg(victim.pid, signal.SIGKILL)
        victim.wait(timeout=30)
        for job_id in (job["id"], other["id"]):
            done = wait_for(client, job_id, ("succeeded", "failed"))
            assert done["status"] == "succeeded", client.get(f"/v1/jobs/{job_id}/log").text
            frames = client.get(f"/v1/jobs/{job_id}/frames").json()
            assert len(frames) == 48 and all(f["status"] == "done" for f in frames)
            assert len(referenced(frames)) == 96
        everyone = set()
        for listed in client.get("/v1/jobs", params={"limit": 100}).json()["items"]:
            everyone |= referenced(client.get(f"/v1/jobs/{listed['id']}/frames").json())
        assert sorted(stored_frames(s3)) == sorted(everyone)  # each frame stored once
        # The chunk the dead worker was rendering started again elsewhere: a retry, counted.
        metrics = client.get("/metrics").text
        retries = next(
            line for line in metrics.splitlines() if line.startswith("arcball_chunk_retries_total")
        )
        assert float(retries.split()[-1]) >= 1
    cluster.workers[0] = cluster.add_worker("w0-again")
    with server.client() as client:
        wait_for_workers(client, 2)


def watch_statuses(client: httpx.Client, ids: list[str], stop: threading.Event) -> list[set[str]]:
    """Which of ``ids`` were running at once, sampled until ``stop``."""
    seen: list[set[str]] = []
    while not stop.is_set():
        # One request, one SQL query: a consistent view (asking job by job is not).
        listed = client.get("/v1/jobs", params={"status": "running"}).json()["items"]
        seen.append({j["id"] for j in listed} & set(ids))
        time.sleep(0.05)
    return seen


def finished_at(client: httpx.Client, job_id: str) -> str:
    job = wait_for(client, job_id, ("succeeded", "failed"))
    assert job["status"] == "succeeded", client.get(f"/v1/jobs/{job_id}/log").text
    return str(job["finished_at"])


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    server = Server(tmp_path_factory.mktemp("scheduling") / "data", "--workers", "2").start()
    yield server
    server.stop()


# Long enough to be split into several chunks, so that priorities act within the job. At
# max_depth 6 the chunk rule cuts it into chunks of 19 frames (at 2, the paths end as soon,
# but the rule would make chunks of 48: each of them a wait of 15 s on this machine). The
# rule prices a frame by its options, not its scene: the gnomon's paths leave the scene
# soonest, so its frames take 0.14 s where the knot's take 0.22 s.
LONG = {
    "turntable": {"frames": 300},
    "scene": "gnomon",
    "render": {**TINY, "width": 64, "height": 64, "spp": 64, "max_depth": 6},
}
SHORT = {"turntable": {"frames": 4}, "scene": "gnomon", "render": TINY}


def test_two_jobs_run_at_once_and_a_short_one_is_not_starved(local: Server) -> None:
    with local.client() as client:
        long = submit_and_wait_for_frames(client, {**LONG, "priority": 10}, 1)
        short = client.post("/v1/jobs", json={**SHORT, "priority": 10}).json()
        stop = threading.Event()
        seen: list[set[str]] = []
        watcher = threading.Thread(
            target=lambda: seen.extend(watch_statuses(client, [long["id"], short["id"]], stop))
        )
        watcher.start()
        try:
            short_done = finished_at(client, short["id"])
        finally:
            stop.set()
            watcher.join()
        assert {long["id"], short["id"]} in seen  # both running at once
        # The short one is done while the long one still runs: it was not held behind it.
        after = client.get(f"/v1/jobs/{long['id']}").json()
        assert after["status"] == "running" and after["frames_done"] < after["frames_total"]
        assert short_done and not after["finished_at"]
        client.post(f"/v1/jobs/{long['id']}/cancel")
        wait_for(client, long["id"], ("canceled",))


def test_a_later_high_priority_job_finishes_first_and_priority_changes_apply(
    local: Server,
) -> None:
    with local.client() as client:
        low = submit_and_wait_for_frames(client, {**LONG, "priority": 0}, 1)
        # Ten chunks and four, of 4 frames each (chunks.chunk_frames), so that each job's
        # order shows in its chunks.
        medium = client.post(
            "/v1/jobs", json={**LONG, "turntable": {"frames": 40}, "priority": 0}
        ).json()
        high = client.post(
            "/v1/jobs", json={**LONG, "turntable": {"frames": 16}, "priority": 90}
        ).json()
        # A running job's priority changes too: the medium one overtakes the low one.
        wait_for(client, medium["id"], ("running",))
        raised = client.patch(f"/v1/jobs/{medium['id']}", json={"priority": 50})
        assert raised.status_code == 200 and raised.json()["priority"] == 50
        high_done = finished_at(client, high["id"])
        medium_done = finished_at(client, medium["id"])
        assert high_done < medium_done
        # The low one, first in and 300 frames long, is still running: it finishes last.
        low_now = client.get(f"/v1/jobs/{low['id']}").json()
        assert low_now["status"] == "running" and low_now["frames_done"] < 300
        client.post(f"/v1/jobs/{low['id']}/cancel")
        wait_for(client, low["id"], ("canceled",))


def test_max_running_bounds_the_jobs_in_flight(tmp_path: Path) -> None:
    limits = tmp_path / "limits.json"
    limits.write_text(json.dumps({"max_running": 1}))
    server = Server(tmp_path / "data", "--workers", "2", "--limits", str(limits)).start()
    try:
        with server.client() as client:
            assert client.get("/v1/limits").json()["max_running"] == 1
            ids = [
                client.post("/v1/jobs", json={**SHORT, "turntable": {"frames": 8}}).json()["id"]
                for _ in range(3)
            ]
            stop = threading.Event()
            seen: list[set[str]] = []
            watcher = threading.Thread(
                target=lambda: seen.extend(watch_statuses(client, ids, stop))
            )
            watcher.start()
            try:
                for job_id in ids:
                    finished_at(client, job_id)
            finally:
                stop.set()
                watcher.join()
            assert max(len(s) for s in seen) == 1
    finally:
        server.stop()
