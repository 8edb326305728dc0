"""Datasets over a catalogue: assets carry tags, a batch selects them by tag or id and gives each
its own dataset, its manifest lists every asset's outputs a line each, and a batch whose jobs
were stopped resumes."""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Iterator

import httpx
import pytest
import trimesh

from .helpers import Server, wait_for

TINY = {"width": 24, "height": 24, "spp": 1, "max_depth": 2}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    running = Server(tmp_path_factory.mktemp("catalogue") / "data", "--workers", "1").start()
    yield running
    running.stop()


def upload(client: httpx.Client, name: str, mesh: trimesh.Trimesh, tags: str | None) -> dict:
    data = mesh.export(file_type="ply")
    params = {"name": name, **({"tags": tags} if tags else {})}
    answer = client.post("/v1/assets", params=params, content=data,
                         headers={"content-type": "application/octet-stream"})  # fmt: skip
    assert answer.status_code == 201, answer.text
    return answer.json()


def test_a_batch_over_tagged_assets_gives_each_its_dataset_and_a_manifest(server: Server) -> None:
    with server.client() as client:
        box = upload(client, "box.ply", trimesh.creation.box((1.0, 0.6, 0.4)), "furniture,wood")
        ball = upload(client, "ball.ply", trimesh.creation.icosphere(2, 0.5), "toys")
        cone = upload(client, "cone.ply", trimesh.creation.cone(0.4, 1.0), None)
        assert box["tags"] == ["furniture", "wood"] and cone["tags"] == []
        retagged = client.patch(f"/v1/assets/{cone['id']}", json={"tags": ["toys"]})
        assert retagged.status_code == 200 and retagged.json()["tags"] == ["toys"]
        toys = client.get("/v1/assets", params={"tag": "toys"}).json()
        assert [a["id"] for a in toys["items"]] == [ball["id"], cone["id"]] and toys["total"] == 2
        body = {"assets": {"tags": ["toys"], "ids": [box["id"]]}, "orbit": {"views": 2},
                "renders": [TINY], "dataset": {"format": ["nerfstudio"], "points": 10}}  # fmt: skip
        created = client.post("/v1/batches", json=body)
        assert created.status_code == 202, created.text
        batch = created.json()
        assert sorted(j["scene"] for j in batch["jobs"]) == sorted(
            f"asset:{a['id']}" for a in (box, ball, cone)
        )
        for job in batch["jobs"]:
            wait_for(client, job["id"], ("succeeded",), timeout=240)
        manifest = client.get(f"/v1/batches/{batch['id']}/manifest.jsonl")
        assert manifest.headers["content-type"].startswith("application/jsonl")
        lines = [json.loads(line) for line in manifest.text.splitlines()]
        assert {line["scene"] for line in lines} == {j["scene"] for j in batch["jobs"]}
        for line in lines:
            assert (
                line["status"] == "succeeded" and line["frames_done"] == line["frames_total"] == 2
            )
            archive = zipfile.ZipFile(io.BytesIO(client.get(line["links"]["dataset"]).content))
            assert len(json.loads(archive.read("transforms.json"))["frames"]) == 2


def test_a_stopped_catalogue_resumes_and_bad_selections_are_refused(server: Server) -> None:
    with server.client() as client:
        ring = upload(client, "ring.ply", trimesh.creation.annulus(0.3, 0.5, 0.2), "rings")
        body = {"assets": {"tags": ["rings"]}, "orbit": {"views": 40}, "renders": [TINY]}
        batch = client.post("/v1/batches", json=body).json()
        job = batch["jobs"][0]
        assert client.post(f"/v1/jobs/{job['id']}/cancel").status_code == 200
        wait_for(client, job["id"], ("canceled", "succeeded"))
        resumed = client.post(f"/v1/batches/{batch['id']}/retry")
        assert resumed.status_code == 200 and resumed.json()["jobs"][0]["status"] in (
            "queued",
            "running",
            "succeeded",
        )
        assert wait_for(client, job["id"], ("succeeded",), timeout=240)["frames_done"] == 40
        assert client.get(f"/v1/assets/{ring['id']}").json()["tags"] == ["rings"]
        for bad, field in (
            ({"assets": {"tags": ["nothing-has-this"]}}, "assets"),
            ({"assets": {"tags": ["bad tag!"]}}, "assets.tags"),
            ({"assets": {}}, "assets"),
            ({"scenes": ["die"], "assets": {"tags": ["rings"]}}, "scenes or assets"),
        ):
            refused = client.post("/v1/batches", json={**bad, "renders": [TINY]})
            assert refused.status_code == 422 and field in refused.text, refused.text
        refused = client.post("/v1/assets", params={"name": "x.ply", "tags": "a b"}, content=b"ply")
        assert refused.status_code == 422 and "tags" in refused.text
