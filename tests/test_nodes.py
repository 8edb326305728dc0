"""Two API nodes on one PostgreSQL database, one Dask cluster and one store, on loopback.

Either node answers for every job (its event stream too); one of them leads, and the other
takes over within 15 s of the leader's SIGKILL. A node that loses the database answers 503
and comes back by itself. (The same, on hosts that really are separate, is the cluster bed.)
"""

from __future__ import annotations

import re
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from .helpers import TINY, DaskCluster, Server, cli, iter_sse_events, wait_for, wait_for_workers
from .postgres import PostgresServer

SHORT = {"turntable": {"frames": 3}, "scene": "gnomon", "render": TINY}
#: Long enough to be running when its leader dies, short enough to finish soon after.
LONGER = {"turntable": {"frames": 32}, "scene": "gnomon", "render": {**TINY, "spp": 4}}
TAKEOVER_S = 15.0


class Nodes:
    def __init__(self, root: Path, database: PostgresServer, cluster: DaskCluster) -> None:
        self.database = database
        url = database.fresh()
        common = ["--database", url, "--scheduler", cluster.address, "--store", str(root / "store")]
        self.nodes = {
            name: Server(root / name / "data", *common, "--node", name) for name in ("a", "b")
        }

    def leading(self) -> list[str]:
        """The names of the nodes whose metrics say they lead (those that answer)."""
        found = []
        for name, node in self.nodes.items():
            try:
                text = httpx.get(f"{node.url}/metrics", timeout=5).text
            except httpx.TransportError:
                continue
            if re.search(rf'arcball_leader{{node="{name}"}} 1\.0', text):
                found.append(name)
        return found

    def leader_and_follower(self) -> tuple[Server, Server]:
        deadline = time.monotonic() + 30
        while len(leading := self.leading()) != 1:
            assert time.monotonic() < deadline, f"leaders: {leading}"
            time.sleep(0.2)
        (leader,) = leading
        return self.nodes[leader], next(n for k, n in self.nodes.items() if k != leader)


@pytest.fixture(scope="module")
def nodes(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Nodes]:
    import shutil
    import tempfile

    root = tmp_path_factory.mktemp("nodes")
    folder = Path(tempfile.mkdtemp(prefix="arcball-pg-"))  # the postgres user's to enter
    database = PostgresServer(folder)
    with database.running(), DaskCluster(root / "cluster", workers=1) as cluster:
        made = Nodes(root, database, cluster)
        for node in made.nodes.values():
            (node.data_dir.parent).mkdir(parents=True)
            node.start()
        try:
            with made.nodes["a"].client() as client:
                wait_for_workers(client, 1)
            yield made
        finally:
            for node in made.nodes.values():
                node.stop()
    shutil.rmtree(folder, ignore_errors=True)


def test_either_node_answers_for_every_job_and_streams_the_others_events(nodes: Nodes) -> None:
    leader, follower = nodes.leader_and_follower()
    with leader.client() as first, follower.client() as second:
        job = second.post("/v1/jobs", json=SHORT, headers={"Idempotency-Key": "k"}).json()
        again = first.post("/v1/jobs", json=SHORT, headers={"Idempotency-Key": "k"})
        assert again.json()["id"] == job["id"]  # one key, whichever node it reaches
        # The follower's stream follows what the leader's runner writes.
        kinds = [kind for _, kind, _ in iter_sse_events(second, job["id"])]
        assert kinds[-1] == "status" and "progress" in kinds
        assert second.get(f"/v1/jobs/{job['id']}").json()["status"] == "succeeded"
        frame = f"/v1/jobs/{job['id']}/frames/2.exr"
        assert first.get(frame).content == second.get(frame).content != b""
        listed = {j["id"] for j in first.get("/v1/jobs").json()["items"]}
        assert job["id"] in listed


def test_the_follower_takes_over_within_15_s_of_the_leaders_kill(nodes: Nodes) -> None:
    leader, follower = nodes.leader_and_follower()
    with follower.client() as client:
        job = client.post("/v1/jobs", json=LONGER).json()
        deadline = time.monotonic() + 60
        while client.get(f"/v1/jobs/{job['id']}").json()["frames_done"] < 2:
            assert time.monotonic() < deadline, "the leader never rendered a frame"
            time.sleep(0.05)
        leader.stop(signal.SIGKILL)
        killed = time.monotonic()
        while nodes.leading() != [next(k for k, n in nodes.nodes.items() if n is follower)]:
            assert time.monotonic() - killed < TAKEOVER_S, "no takeover within 15 s"
            time.sleep(0.1)
        took = time.monotonic() - killed
        print(f"takeover after the leader's SIGKILL: {took:.1f} s")
        done = wait_for(client, job["id"], ("succeeded", "failed"), timeout=180)
        assert done["status"] == "succeeded" and done["frames_done"] == 32
        frames = client.get(f"/v1/jobs/{job['id']}/frames").json()
        assert len(frames) == 32 and all(f["status"] == "done" for f in frames)
        log = client.get(f"/v1/jobs/{job['id']}/log").text
        assert "restart" in log  # requeued by the new leader, as a restart would
    nodes.nodes[next(k for k, n in nodes.nodes.items() if n is leader)] = leader.restarted()


def _problem(response: httpx.Response) -> dict[str, Any]:
    assert response.headers["content-type"] == "application/problem+json", response.text
    body: dict[str, Any] = response.json()
    return body


def test_a_node_that_loses_the_database_answers_503_and_recovers(nodes: Nodes) -> None:
    leader, follower = nodes.leader_and_follower()
    nodes.database.stop("immediate")
    try:
        for node in (leader, follower):
            with node.client() as client:
                refused = client.post("/v1/jobs", json=SHORT)
                assert refused.status_code == 503 and refused.headers["retry-after"] == "5"
                assert "database" in _problem(refused)["detail"]
                ready = client.get("/readyz")
                assert ready.status_code == 503
                assert "database unreachable" in _problem(ready)["detail"]
                assert client.get("/healthz").status_code == 200
    finally:
        nodes.database.start()
    with follower.client() as client:
        deadline = time.monotonic() + 30
        while (made := client.post("/v1/jobs", json=SHORT)).status_code == 503:
            assert time.monotonic() < deadline, "the node did not come back"
            time.sleep(0.5)
        assert made.status_code == 202, made.text
        assert wait_for(client, made.json()["id"], ("succeeded",), timeout=120)
        assert client.get("/readyz").status_code == 200
    assert len(nodes.leading()) == 1


def test_a_database_that_does_not_answer_at_start_is_one_line_and_exit_2(tmp_path: Path) -> None:
    for database, said in (
        ("postgresql://nobody@127.0.0.1:1/jobs", "127.0.0.1:1/jobs does not answer"),
        ("mysql://db/jobs", "not a postgresql://USER@HOST:PORT/DB address"),
    ):
        refused = cli("serve", "--data-dir", str(tmp_path), "--database", database)
        assert refused.returncode == 2 and said in refused.stderr
        assert len(refused.stderr.strip().splitlines()) == 1, refused.stderr
