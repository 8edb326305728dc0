"""Deleting jobs: by hand, after a retention period, and to keep the frame store in bounds."""

from __future__ import annotations

import json
from pathlib import Path

import httpx

from .helpers import Server, cli, wait_for

TINY = {"width": 16, "height": 16, "spp": 1, "max_depth": 2}
BODY = {"turntable": {"frames": 3}, "scene": "gnomon", "render": TINY}


def stored(data: Path) -> set[str]:
    return {p.name for p in (data / "artifacts").rglob("*") if p.is_file()}


def digests(client: httpx.Client, job_id: str) -> set[str]:
    frames = client.get(f"/v1/jobs/{job_id}/frames").json()
    return {f[kind] for f in frames for kind in ("exr", "png")}


def test_delete_keeps_what_another_job_shares(tmp_path: Path) -> None:
    data = tmp_path / "data"
    server = Server(data, "--workers", "1").start()
    try:
        with server.client() as client:
            first, second = (client.post("/v1/jobs", json=BODY).json() for _ in range(2))
            long = {**BODY, "scene": "die", "turntable": {"frames": 400}}
            blocker = client.post("/v1/jobs", json=long).json()
            for job in (first, second):
                wait_for(client, job["id"], ("succeeded",))
            first_files, second_files = (digests(client, job["id"]) for job in (first, second))
            assert first_files & second_files  # the same PNGs, stored once for both
            assert first_files | second_files <= stored(data)
            refused = client.delete(f"/v1/jobs/{blocker['id']}")
            assert refused.status_code == 409 and "cancel it first" in refused.json()["detail"]

            assert client.delete(f"/v1/jobs/{first['id']}").status_code == 204
            assert client.get(f"/v1/jobs/{first['id']}").status_code == 404
            assert client.delete(f"/v1/jobs/{first['id']}").status_code == 404
            assert not (data / "jobs" / first["id"]).exists()
            assert stored(data) & first_files == second_files & first_files  # shared: kept
            assert client.get(f"/v1/jobs/{second['id']}/frames/2.exr").status_code == 200

            deleted = cli("delete", second["id"], "--server", server.url)
            assert deleted.returncode == 0 and "deleted" in deleted.stdout, deleted.stderr
            assert not stored(data) & (first_files | second_files)
            client.post(f"/v1/jobs/{blocker['id']}/cancel")
            wait_for(client, blocker["id"], ("canceled",))
            assert client.delete(f"/v1/jobs/{blocker['id']}").status_code == 204
    finally:
        server.stop()


def test_a_full_store_refuses_with_507_until_retention_makes_room(tmp_path: Path) -> None:
    data = tmp_path / "data"
    (tmp_path / "limits.json").write_text(json.dumps({"max_store_bytes": 1}))
    limits = ("--limits", str(tmp_path / "limits.json"))
    server = Server(data, "--workers", "1", *limits).start()
    try:
        with server.client() as client:
            old = client.post("/v1/jobs", json=BODY).json()
            wait_for(client, old["id"], ("succeeded",))
            full = client.post("/v1/jobs", json=BODY)
            assert full.status_code == 507, full.text
            assert full.headers["content-type"].startswith("application/problem+json")
            assert "DELETE /v1/jobs/ID" in full.json()["detail"]
    finally:
        server.stop()
    kept = Server(data, "--workers", "1", *limits, "--retention-days", "365").start()
    try:
        with kept.client() as client:
            new = client.post("/v1/jobs", json={**BODY, "scene": "die"})
            assert new.status_code == 202, new.text  # the oldest finished job made room
            assert client.get(f"/v1/jobs/{old['id']}").status_code == 404
            wait_for(client, new.json()["id"], ("succeeded",))
    finally:
        kept.stop()


def test_jobs_past_the_retention_period_are_deleted(tmp_path: Path) -> None:
    data = tmp_path / "data"
    server = Server(data, "--workers", "1").start()
    try:
        with server.client() as client:
            job = client.post("/v1/jobs", json=BODY).json()
            wait_for(client, job["id"], ("succeeded",))
    finally:
        server.stop()
    # A thousandth of a second's retention: the first pass, at start, finds the job expired.
    expiring = Server(data, "--workers", "1", "--retention-days", str(1e-3 / 86400)).start()
    try:
        with expiring.client() as client:
            assert client.get(f"/v1/jobs/{job['id']}").status_code == 404
            assert stored(data) == set() and not (data / "jobs" / job["id"]).exists()
    finally:
        expiring.stop()
