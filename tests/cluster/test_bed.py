"""The service on separate hosts: two API nodes on PostgreSQL, a real S3 gateway, a Dask
scheduler and two workers, each in a network namespace of its own (``make test-cluster``).

100 small jobs go in, alternating between the nodes, while the leading node is SIGKILLed,
``worker-1`` is cut off for 20 s, the scheduler is restarted and the store is cut off for
20 s. Every job must succeed, each frame be recorded once, every download work from either
node, and no frame lie anywhere but in the store.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from .bed import Bed

pytestmark = pytest.mark.cluster

JOBS = 100
BODY = {"turntable": {"frames": 2}, "scene": "gnomon", "render": {"width": 16, "height": 16, "spp": 1, "max_depth": 2}}  # fmt: skip
CUT_S = 20.0
TAKEOVER_S = 15.0


@pytest.fixture(scope="module")
def bed() -> Iterator[tuple[Bed, str]]:
    if os.geteuid() != 0:
        pytest.fail("the cluster bed makes network namespaces: run it as root (CI does)")
    made = Bed()
    with made.running():
        token = made.start_all()
        yield made, token


def _client(bed: Bed, name: str, token: str) -> httpx.Client:
    headers = {"Authorization": f"Bearer {token}"}
    return httpx.Client(base_url=bed.api_url(name), headers=headers, timeout=30)


def _leader(bed: Bed, token: str) -> str:
    found = _leader_or_none(bed, token)
    assert found is not None, "no node leads"
    return found


def _leader_or_none(bed: Bed, token: str) -> str | None:
    for name in ("api-1", "api-2"):
        try:
            with _client(bed, name, token) as client:
                text = client.get("/metrics").text
        except httpx.TransportError:
            continue
        if re.search(rf'arcball_leader{{node="{name}"}} 1\.0', text):
            return name
    return None


def _listening(bed: Bed, host: str) -> set[str]:
    """The addresses the host's processes listen on (TCP)."""
    shown = subprocess.run(
        ["ip", "netns", "exec", bed.hosts[host].namespace, "ss", "-Hltn"],
        check=True, capture_output=True, text=True,
    ).stdout  # fmt: skip
    return {line.split()[3].rsplit(":", 1)[0] for line in shown.splitlines()}


def test_each_host_binds_its_own_address_and_sees_only_its_own_folder(
    bed: tuple[Bed, str],
) -> None:
    made, _ = bed
    for name, host in made.hosts.items():
        assert _listening(made, name) == {host.address}, name
    (made.hosts["api-1"].folder / "data" / "marker").write_text("api-1's")
    for pid in made.pids("worker-1", "worker"):
        seen = Path(f"/proc/{pid}/root") / str(made.hosts["api-1"].folder).lstrip("/")
        assert list(seen.iterdir()) == []  # an empty, read-only tmpfs in its mount namespace
        with pytest.raises(OSError):
            (seen / "probe").write_text("x")


def _while(bed: Bed, token: str, progress: Callable[[], int]) -> list[str]:
    """The disruptions, one after another as the jobs progress; what was done, with times."""
    said: list[str] = []

    def after(done: int) -> None:
        while progress() < done:
            time.sleep(0.2)

    after(10)
    leader = _leader(bed, token)
    bed.kill(leader, "serve")
    killed = time.monotonic()
    said.append(f"{killed:.1f} SIGKILL {leader}")
    while (other := _leader_or_none(bed, token)) in (None, leader):
        assert time.monotonic() - killed < TAKEOVER_S, "no node took over within 15 s"
        time.sleep(0.1)
    said.append(f"{time.monotonic():.1f} {other} leads, {time.monotonic() - killed:.1f} s later")
    after(30)
    bed.cut("worker-1")
    said.append(f"{time.monotonic():.1f} cut worker-1")
    time.sleep(CUT_S)
    bed.restore("worker-1")
    bed.restart(leader, "serve")  # back, as a follower
    # Up before the next disruption: a node that starts while its store is cut exits (it
    # checks the store first), and nothing here restarts a node as an orchestrator would.
    bed.wait_ready(f"{bed.api_url(leader)}/healthz")
    said.append(f"{time.monotonic():.1f} {leader} back")
    after(50)
    bed.kill("scheduler", "scheduler")
    bed.restart("scheduler", "scheduler")
    said.append(f"{time.monotonic():.1f} restarted the scheduler")
    after(70)
    bed.cut("store")
    said.append(f"{time.monotonic():.1f} cut the store")
    time.sleep(CUT_S)
    bed.restore("store")
    said.append(f"{time.monotonic():.1f} store back")
    return said


def _submit(bed: Bed, token: str, n: int) -> str:
    """Job ``n``, on api-1 or api-2 in turn; retried on the other while one is down."""
    for attempt in range(240):
        name = ("api-1", "api-2")[(n + attempt) % 2]
        try:
            with _client(bed, name, token) as client:
                made = client.post("/v1/jobs", json=BODY, headers={"Idempotency-Key": f"job-{n}"})
        except httpx.TransportError:
            continue
        if made.status_code == 202:
            return str(made.json()["id"])
        assert made.status_code == 503, made.text
        time.sleep(0.5)
    raise AssertionError(f"job {n} was never accepted")


def _statuses(bed: Bed, token: str, ids: list[str]) -> dict[str, dict[str, Any]]:
    for name in ("api-2", "api-1"):
        try:
            with _client(bed, name, token) as client:
                return {i: client.get(f"/v1/jobs/{i}").json() for i in ids}
        except (httpx.TransportError, json.JSONDecodeError):
            continue
    return {}


def test_a_hundred_jobs_survive_a_dead_leader_a_cut_worker_a_restarted_scheduler_and_a_cut_store(
    bed: tuple[Bed, str],
) -> None:
    made, token = bed
    ids: list[str] = []
    finished = [0]

    def progress() -> int:
        return finished[0]

    said: list[str] = []
    chaos = threading.Thread(target=lambda: said.extend(_while(made, token, progress)))
    chaos.start()
    deadline = time.monotonic() + 900
    for n in range(JOBS):
        ids.append(_submit(made, token, n))
    jobs: dict[str, dict[str, Any]] = {}
    while time.monotonic() < deadline:
        jobs = _statuses(made, token, ids) or jobs
        finished[0] = sum(
            j.get("status") in ("succeeded", "failed", "canceled") for j in jobs.values()
        )
        if finished[0] == JOBS and not chaos.is_alive():
            break
        time.sleep(1.0)
    chaos.join(timeout=120)
    print("\n".join(said))
    assert len(said) == 7, said  # every disruption happened, while jobs were running
    failed = {
        i: (j["status"], j.get("error")) for i, j in jobs.items() if j["status"] != "succeeded"
    }
    assert not failed, failed
    for n, job_id in enumerate(ids):
        for name in ("api-1", "api-2"):  # every download, from either node
            with _client(made, name, token) as client:
                exr = client.get(f"/v1/jobs/{job_id}/frames/1.exr")
                assert exr.status_code == 200 and exr.content[:4] == b"v/1\x01", name
        with _client(made, ("api-1", "api-2")[n % 2], token) as client:
            log = client.get(f"/v1/jobs/{job_id}/log").text
            frames = [
                json.loads(line.split(" progress: ", 1)[1])
                for line in log.splitlines()
                if " progress: " in line
            ]
            assert sorted(f["frame"] for f in frames) == [0, 1], log  # each frame recorded once
    for name, host in made.hosts.items():
        if name != "store":
            assert not list(host.folder.rglob("*.exr")), f"a frame on {name}"
