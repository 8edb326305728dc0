"""A catalog of hostile requests (``tests/hostile/catalog.json``) against a live server.

Each must be answered with its status as a problem document naming the field at fault,
within its time bound; afterwards the server still answers and has not grown past a bound.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from .helpers import Server, wait_for

CATALOG = json.loads((Path(__file__).parent / "hostile" / "catalog.json").read_text())["cases"]
#: What the whole catalog may add to the server's resident memory.
RSS_GROWTH_BOUND = 256 * 2**20


def generated(spec: dict[str, Any]) -> bytes | Iterator[bytes]:
    """The bodies too large to keep in the catalog."""
    if "samples" in spec:
        samples = ",".join(f"[{i * 1e-3:.3f},{400 + i % 50},300]" for i in range(spec["samples"]))
        return (
            '{"viewport":{"width":800,"height":600},"strokes":[{"samples":[' + samples + "]}]}"
        ).encode()
    if "nested" in spec:
        depth = spec["nested"]
        return (spec["open"] * depth + spec.get("middle", "") + spec["close"] * depth).encode()
    body = spec["repeat"].encode() * spec["bytes"]
    if spec.get("chunked"):  # no Content-Length: the server must count what arrives
        return iter([body[i : i + 1 << 20] for i in range(0, len(body), 1 << 20)])
    return body


def request_of(case: dict[str, Any], job_id: str) -> dict[str, Any]:
    headers = dict(case.get("headers", {}))
    kwargs: dict[str, Any] = {"headers": headers}
    if "json" in case:
        kwargs["json"] = case["json"]
    elif "text" in case or "text_hex" in case or "generate" in case:
        if "generate" in case:
            kwargs["content"] = generated(case["generate"])
        elif "text_hex" in case:
            kwargs["content"] = bytes.fromhex(case["text_hex"])
        else:
            kwargs["content"] = case["text"].encode("utf-8", "surrogatepass")
        headers["content-type"] = case.get("content_type", "application/json")
    return {"method": case["method"], "url": case["path"].replace("{job}", job_id), **kwargs}


@pytest.fixture(scope="module")
def target(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, str]]:
    server = Server(tmp_path_factory.mktemp("hostile") / "data", "--workers", "1").start()
    job = {
        "turntable": {"frames": 2},
        "scene": "die",
        "render": {"width": 16, "height": 16, "spp": 1},
    }
    batch = {"scenes": ["die"], "turntable": {"frames": 2}, "renders": [job["render"]]}
    with server.client() as client:
        made = client.post("/v1/jobs", json=job, headers={"Idempotency-Key": "catalog-job"}).json()
        client.post("/v1/batches", json=batch, headers={"Idempotency-Key": "catalog-batch"})
        wait_for(client, made["id"], ("succeeded",))
    yield server, made["id"]
    server.stop()


def test_the_catalog_is_large_and_covers_every_route() -> None:
    assert len(CATALOG) >= 80
    routes = {case["path"].split("?")[0] for case in CATALOG}
    for route in ("/v1/keyframes", "/v1/jobs", "/v1/batches", "/v1/jobs/{job}/frames/0.exr"):
        assert route in routes


def test_every_hostile_request_is_refused_as_it_should_be(target: tuple[Server, str]) -> None:
    server, job_id = target
    before = server.rss_bytes()
    wrong = []
    with httpx.Client(base_url=server.url, timeout=60) as client:
        for case in CATALOG:
            began = time.monotonic()
            response = client.request(**request_of(case, job_id))
            elapsed = time.monotonic() - began
            problem = (
                response.json()
                if response.headers.get("content-type", "").startswith("application/problem+json")
                else None
            )
            named = problem is not None and case["field"] in (
                problem["detail"] + " " + " ".join(e["path"] for e in problem.get("errors", []))
            )
            if response.status_code != case["status"] or not named or elapsed > case["seconds"]:
                wrong.append(
                    f"{case['name']}: {response.status_code} in {elapsed:.2f} s, "
                    f"{response.text[:200]!r}"
                )
    growth = server.rss_bytes() - before
    assert not wrong, "\n".join(wrong)
    assert growth < RSS_GROWTH_BOUND, f"the server grew by {growth / 2**20:.0f} MiB"
    with server.client() as client:
        assert client.get("/healthz").json()["status"] == "ok"
        assert client.get(f"/v1/jobs/{job_id}/frames/1.exr").status_code == 200  # nothing lost


def test_a_body_at_the_size_limit_is_priced_without_stalling_others(
    target: tuple[Server, str],
) -> None:
    """A drag of ~15 MiB (900 000 samples) is refused in well under a second, and requests
    made meanwhile are answered: its body is parsed off the event loop."""
    server, _ = target
    body = generated({"samples": 900_000})
    assert 14 * 2**20 < len(body) < 16 * 2**20
    waits: list[float] = []
    done = threading.Event()

    def ping() -> None:
        with server.client() as client:
            while not done.is_set():
                began = time.monotonic()
                client.get("/v1/limits")
                waits.append(time.monotonic() - began)
                time.sleep(0.01)

    pinger = threading.Thread(target=ping)
    pinger.start()
    try:
        with server.client() as client:
            time.sleep(0.2)
            began = time.monotonic()
            refused = client.post(
                "/v1/keyframes", content=body, headers={"content-type": "application/json"}
            )
            elapsed = time.monotonic() - began
    finally:
        done.set()
        pinger.join()
    assert refused.status_code == 422 and "more than the limit of 200000" in refused.text
    assert elapsed < 1.5, f"refused in {elapsed:.2f} s"
    assert max(waits) < 1.0, f"another request waited {max(waits):.2f} s"
