"""What an operator watches, on a real server: ``/metrics`` moving with a job, ``/readyz``
naming its dependencies, and ``--log-format json`` lines that carry the request and job ids."""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from prometheus_client.parser import text_string_to_metric_families

from .helpers import SMALL_JOB, Server, as_user, make_token, wait_for


@pytest.fixture(scope="module")
def watched(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, dict[str, str]]]:
    data = tmp_path_factory.mktemp("telemetry") / "data"
    tokens = {"root": make_token(data, "root", admin=True), "alice": make_token(data, "alice")}
    server = Server(data, "--workers", "1", "--auth", "required", "--log-format", "json")
    server.start()
    yield server, tokens
    server.stop()


def scrape(client: httpx.Client) -> dict[tuple[str, tuple[tuple[str, str], ...]], float]:
    """Every sample of ``/metrics``: (name, labels) → value."""
    answer = client.get("/metrics")
    assert answer.status_code == 200, answer.text
    assert answer.headers["content-type"].startswith("text/plain; version=")
    return {
        (sample.name, tuple(sorted(sample.labels.items()))): sample.value
        for family in text_string_to_metric_families(answer.text)
        for sample in family.samples
    }


def test_the_metrics_move_with_a_job(watched: tuple[Server, dict[str, str]]) -> None:
    server, tokens = watched
    with as_user(server, tokens["root"]) as root, as_user(server, tokens["alice"]) as alice:
        before = scrape(root)
        job = alice.post("/v1/jobs", json={**SMALL_JOB, "turntable": {"frames": 3}}).json()
        assert wait_for(alice, job["id"], ("succeeded", "failed"))["status"] == "succeeded"
        after = scrape(root)
        assert alice.get("/metrics").status_code == 403  # an admin's
    with server.client() as nobody:
        assert nobody.get("/metrics").status_code == 401

    def grew(name: str, **labels: str) -> float:
        key = (name, tuple(sorted(labels.items())))
        return after.get(key, 0.0) - before.get(key, 0.0)

    assert grew("arcball_frames_rendered_total") == 3
    assert grew("arcball_frame_seconds_count") == 3 and grew("arcball_frame_seconds_sum") > 0
    assert grew("arcball_frame_seconds_bucket", le="+Inf") == 3
    assert grew("arcball_jobs", status="succeeded") == 1
    assert after[("arcball_jobs", (("status", "running"),))] == 0
    assert after[("arcball_queue_length", ())] == 0
    assert after[("arcball_workers", ())] == 1
    assert grew("arcball_store_bytes") > 0
    assert ("arcball_chunk_retries_total", ()) in after
    assert sum(v for (name, _), v in after.items() if name == "arcball_leader") == 1
    submitted = {"method": "POST", "route": "/v1/jobs", "status": "202"}
    assert grew("arcball_request_seconds_count", **submitted) == 1
    polled = {"method": "GET", "route": "/v1/jobs/{job_id}", "status": "200"}
    assert grew("arcball_request_seconds_count", **polled) >= 1
    routes = {
        dict(labels).get("route") for (name, labels) in after if name.startswith("arcball_request")
    }
    assert job["id"] not in "".join(r or "" for r in routes)  # routes, never raw paths


def test_readyz_names_the_dependencies_it_checked(watched: tuple[Server, dict[str, str]]) -> None:
    server, _ = watched
    with server.client() as client:  # open, as /healthz is
        ready = client.get("/readyz")
    assert ready.status_code == 200
    assert ready.json() == {
        "status": "ready",
        "checks": {"database": "ok", "store": "ok", "scheduler": "ok"},
    }


def test_every_log_line_is_json_with_the_request_and_job_ids(
    watched: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = watched
    with as_user(server, tokens["alice"]) as alice:
        job = alice.post("/v1/jobs", json=SMALL_JOB).json()
        wait_for(alice, job["id"], ("succeeded",))
        traced = alice.get(f"/v1/jobs/{job['id']}", headers={"X-Request-ID": "trace-42"})
        assert traced.headers["x-request-id"] == "trace-42"
        odd = alice.get("/v1/limits", headers={"X-Request-ID": "no spaces\tor tabs"})
        assert len(odd.headers["x-request-id"]) == 16  # replaced by an id of its own
    log = Path(server.data_dir.parent / f"server-{server.port}.log").read_text()
    lines = [json.loads(line) for line in log.splitlines() if line.strip()]
    assert lines and all({"time", "level", "logger", "message"} <= set(line) for line in lines)
    access = [line for line in lines if line.get("request_id") == "trace-42"]
    assert access and access[0]["job_id"] == job["id"] and "200" in access[0]["message"]
    ended = [line for line in lines if line["message"] == f"job {job['id']} succeeded"]
    assert ended and ended[0]["job_id"] == job["id"] and "request_id" not in ended[0]


def test_sigusr1_dumps_every_threads_stack_of_the_server_and_its_worker(tmp_path: Path) -> None:
    # How a hung server is read: kill -USR1 to its group writes each process' stacks to its
    # log (the tests' helper does it to a server that does not start), and nothing stops.
    server = Server(tmp_path / "data", "--workers", "1").start()
    try:
        assert server.process is not None
        log = tmp_path / f"server-{server.port}.log"
        before = log.read_text(errors="replace")
        os.killpg(server.process.pid, signal.SIGUSR1)
        deadline = time.monotonic() + 10
        while log.read_text(errors="replace").count("Current thread") < 2:
            assert time.monotonic() < deadline, log.read_text(errors="replace")[-3000:]
            time.sleep(0.1)
        dumped = log.read_text(errors="replace")[len(before) :]
        assert "cli/serve.py" in dumped  # the server's main thread
        assert "multiprocessing/spawn.py" in dumped  # a worker's, started by its nanny
        assert httpx.get(f"{server.url}/healthz", timeout=5).status_code == 200
    finally:
        server.stop()
