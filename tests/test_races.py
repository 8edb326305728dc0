"""Check-then-act races, run with threads against a live server: each state change checks
the state it changes in one transaction, so of two requests that race one wins and the
other is told why (409 or 404), never a 500, a broken asset or a truncated download."""

from __future__ import annotations

import io
import json
import sqlite3
import threading
import time
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.helpers import SLOW_JOB, SMALL_JOB, TINY, Server, as_user, make_token, wait_for
from tests.modelfiles import triangle_usda


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, dict[str, str]]]:
    root = tmp_path_factory.mktemp("races")
    data = root / "data"
    tokens = {name: make_token(data, name) for name in ("alice", "bob", "carol")}
    (root / "limits.json").write_text(json.dumps({"max_running_per_owner": 1}))
    server = Server(
        data, "--workers", "2", "--auth", "required", "--limits", str(root / "limits.json")
    )
    server.start()
    yield server, tokens
    server.stop()


def _at_once(*calls: Callable[[], Any]) -> list[Any]:
    """Each call on a thread of its own, released together; their results in order."""
    barrier = threading.Barrier(len(calls))
    results: list[Any] = [None] * len(calls)

    def run(index: int) -> None:
        barrier.wait()
        results[index] = calls[index]()

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(calls))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return results


@pytest.fixture
def blocked(served: tuple[Server, dict[str, str]]) -> Iterator[httpx.Client]:
    """Alice's client while her slow job runs: her next jobs wait in the queue behind it."""
    server, tokens = served
    with as_user(server, tokens["alice"]) as alice:
        slow = alice.post("/v1/jobs", json=SLOW_JOB).json()
        wait_for(alice, slow["id"], ("running",))
        alice.slow_id = slow["id"]  # type: ignore[attr-defined]
        yield alice
        alice.post(f"/v1/jobs/{slow['id']}/cancel")


def _canceled_in_queue(alice: httpx.Client) -> str:
    job = alice.post("/v1/jobs", json=SMALL_JOB).json()
    canceled = alice.post(f"/v1/jobs/{job['id']}/cancel").json()
    assert canceled["status"] == "canceled", canceled
    return str(job["id"])


def test_of_30_simultaneous_retries_one_is_accepted_and_no_frame_starts_twice(
    served: tuple[Server, dict[str, str]], blocked: httpx.Client
) -> None:
    server, tokens = served
    job_id = _canceled_in_queue(blocked)
    clients = [as_user(server, tokens["alice"]) for _ in range(30)]
    try:
        answers = _at_once(*[lambda c=c: c.post(f"/v1/jobs/{job_id}/retry") for c in clients])
    finally:
        for client in clients:
            client.close()
    statuses = sorted(a.status_code for a in answers)
    assert statuses == [200] + [409] * 29, statuses
    blocked.post(f"/v1/jobs/{blocked.slow_id}/cancel")  # type: ignore[attr-defined]
    wait_for(blocked, job_id, ("succeeded",))
    frames = blocked.get(f"/v1/jobs/{job_id}/frames").json()
    assert [f["attempts"] for f in frames] == [1, 1], frames


def test_retry_racing_delete_never_answers_5xx(
    served: tuple[Server, dict[str, str]], blocked: httpx.Client
) -> None:
    for _ in range(20):
        job_id = _canceled_in_queue(blocked)
        retried, deleted = _at_once(
            lambda job_id=job_id: blocked.post(f"/v1/jobs/{job_id}/retry"),
            lambda job_id=job_id: blocked.delete(f"/v1/jobs/{job_id}"),
        )
        assert retried.status_code in (200, 404, 409), retried.text
        assert deleted.status_code in (204, 404, 409), deleted.text
        assert (retried.status_code == 200) != (deleted.status_code == 204)
        now = blocked.get(f"/v1/jobs/{job_id}")
        if deleted.status_code == 204:
            assert now.status_code == 404
        else:
            assert now.json()["status"] == "queued"
            blocked.post(f"/v1/jobs/{job_id}/cancel")


def test_frames_zip_racing_delete_is_whole_or_404(served: tuple[Server, dict[str, str]]) -> None:
    server, tokens = served
    with as_user(server, tokens["bob"]) as bob:
        jobs = [bob.post("/v1/jobs", json=SMALL_JOB).json()["id"] for _ in range(10)]
        for job_id in jobs:
            wait_for(bob, job_id, ("succeeded",))
        for job_id in jobs:
            zipped, deleted = _at_once(
                lambda job_id=job_id: bob.get(f"/v1/jobs/{job_id}/frames.zip"),
                lambda job_id=job_id: bob.delete(f"/v1/jobs/{job_id}"),
            )
            assert deleted.status_code == 204, deleted.text
            assert zipped.status_code in (200, 404), zipped.text
            if zipped.status_code == 200:
                with zipfile.ZipFile(io.BytesIO(zipped.content)) as archive:
                    assert archive.testzip() is None
                    assert {"frames/frame.0000.exr", "animation.usda"} <= set(archive.namelist())


def test_one_owner_deleting_an_asset_never_breaks_anothers_upload_of_the_same_bytes(
    served: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = served
    upload = {"params": {"name": "m.usda"}, "headers": {"Content-Type": "application/octet-stream"}}
    with as_user(server, tokens["alice"]) as alice, as_user(server, tokens["bob"]) as bob:
        for round_ in range(20):
            data = triangle_usda(round_)
            made = alice.post("/v1/assets", content=data, **upload)  # type: ignore[arg-type]
            assert made.status_code == 201, made.text
            asset_id = made.json()["id"]
            deleted, uploaded = _at_once(
                lambda asset_id=asset_id: alice.delete(f"/v1/assets/{asset_id}"),
                lambda data=data: bob.post("/v1/assets", content=data, **upload),  # type: ignore[arg-type]
            )
            assert deleted.status_code == 204, deleted.text
            if uploaded.status_code == 409:
                assert "being deleted" in uploaded.json()["detail"]
                continue
            assert uploaded.status_code == 201, uploaded.text
            preview = bob.get(f"/v1/assets/{asset_id}/preview-mesh")
            assert preview.status_code == 200, preview.text
            assert bob.delete(f"/v1/assets/{asset_id}").status_code == 204


def _stored_digests(data: Path) -> set[str]:
    return {p.name for p in (data / "artifacts").rglob("*") if p.is_file()}


def _referenced_digests(data: Path) -> set[str]:
    with sqlite3.connect(data / "jobs.sqlite3") as db:
        rows = db.execute("SELECT exr, png, thumb FROM frames").fetchall()
    return {d for row in rows for d in row if d}


def test_run_cancel_delete_leaves_no_unreferenced_file(
    served: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = served
    # Stopped at four frames; few enough that its chunks are short (the frames of a chunk
    # canceled while it renders are stored after the job's end, and swept after that).
    many = {"turntable": {"frames": 48}, "scene": "gnomon", "render": {**TINY, "spp": 4}}
    with as_user(server, tokens["carol"]) as carol:
        for _ in range(5):
            job = carol.post("/v1/jobs", json=many).json()
            deadline = time.monotonic() + 60
            while carol.get(f"/v1/jobs/{job['id']}").json()["frames_done"] < 4:
                assert time.monotonic() < deadline, "the job never rendered a frame"
                time.sleep(0.05)
            carol.post(f"/v1/jobs/{job['id']}/cancel")
            # A job that rendered its last frames before the cancel came is as good a test.
            wait_for(carol, job["id"], ("canceled", "succeeded"))
            assert carol.delete(f"/v1/jobs/{job['id']}").status_code == 204
    deadline = time.monotonic() + 30
    while left := _stored_digests(server.data_dir) - _referenced_digests(server.data_dir):
        assert time.monotonic() < deadline, f"{len(left)} unreferenced frame file(s) stayed"
        time.sleep(0.5)
