"""The routes the control room stands on, over real HTTP: prices before submission, one
stream of every job's changes, the batches listed, and a frame's layers as float32."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import OpenImageIO as oiio
import pytest

from .helpers import Server, as_user, make_token, wait_for

SMALL = {"width": 32, "height": 24, "spp": 2}


@pytest.fixture(scope="module")
def users(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, httpx.Client]]:
    data = tmp_path_factory.mktemp("control-api") / "data"
    tokens = {name: make_token(data, name, admin=name == "root") for name in ("ann", "ben", "root")}
    server = Server(data, "--workers", "1", "--auth", "required").start()
    clients = {name: as_user(server, token) for name, token in tokens.items()}
    yield clients
    for client in clients.values():
        client.close()
    server.stop()


def test_a_job_is_priced_as_it_would_be_admitted_and_nothing_is_queued(
    users: dict[str, httpx.Client],
) -> None:
    ann = users["ann"]
    before = ann.get("/v1/jobs").json()["total"]
    orbit = {"scene": "gnomon", "orbit": {"views": 6, "pattern": "ring"}, "render": SMALL}
    price = ann.post("/v1/jobs/price", json=orbit).json()
    assert (price["frames"], price["pixels"], price["spp"]) == (6, 32 * 24, 2)
    assert price["pixel_samples"] == 6 * 32 * 24 * 2
    assert price["limits"]["max_frames"] == 2000
    directions = np.array(price["directions"])
    assert directions.shape == (6, 3) and np.allclose(np.linalg.norm(directions, axis=1), 1)
    assert np.allclose(directions[:, 1], 0)  # a ring at the band's middle: the equator
    turntable = {"scene": "die", "turntable": {"frames": 9}, "render": SMALL}
    assert ann.post("/v1/jobs/price", json=turntable).json()["directions"] is None
    refused = ann.post("/v1/jobs/price", json={**orbit, "orbit": {"views": 3000}})
    assert refused.status_code == 422
    assert refused.json()["errors"][0]["path"] == "orbit.views"
    unknown = ann.post("/v1/jobs/price", json={**turntable, "scene": "asset:" + "0" * 64})
    assert unknown.status_code == 422 and "upload the model first" in unknown.text
    assert ann.get("/v1/jobs").json()["total"] == before


def test_a_batch_is_priced_summed_and_its_refusal_names_the_scene_and_render(
    users: dict[str, httpx.Client],
) -> None:
    batch = {"scenes": ["die", "globe"], "turntable": {"frames": 4},
             "renders": [SMALL, {**SMALL, "spp": 8}]}  # fmt: skip
    price = users["ann"].post("/v1/batches/price", json=batch).json()
    assert (price["jobs"], price["frames"]) == (4, 16)
    assert price["pixel_samples"] == 4 * 32 * 24 * (2 + 8) * 2
    bad = {**batch, "renders": [SMALL, {**SMALL, "width": 4096, "height": 4096}]}
    refused = users["ann"].post("/v1/batches/price", json=bad)
    assert refused.status_code == 422
    assert refused.json()["errors"][0]["path"].startswith("renders[1]")


def read_events(client: httpx.Client, seconds: float, into: list[dict]) -> None:
    """The ``job`` events of ``GET /v1/events`` until ``seconds`` pass with none."""
    try:
        with client.stream("GET", "/v1/events", timeout=httpx.Timeout(5, read=seconds)) as stream:
            kind = None
            for line in stream.iter_lines():
                if line.startswith("event: "):
                    kind = line.removeprefix("event: ")
                elif line.startswith("data: ") and kind == "job":
                    into.append(json.loads(line.removeprefix("data: ")))
    except httpx.ReadTimeout:
        return  # quiet for long enough: every change has been sent


def test_one_stream_carries_every_change_to_the_callers_jobs_and_no_one_elses(
    users: dict[str, httpx.Client],
) -> None:
    seen: dict[str, list[dict]] = {"ann": [], "ben": [], "root": []}
    readers = [
        threading.Thread(target=read_events, args=(users[name], 4.0, seen[name])) for name in seen
    ]
    for reader in readers:
        reader.start()
    time.sleep(1.0)
    body = {"scene": "die", "turntable": {"frames": 3}, "render": SMALL}
    first, second = (users["ann"].post("/v1/jobs", json=body).json()["id"] for _ in range(2))
    wait_for(users["ann"], second, ("succeeded",))
    for reader in readers:
        reader.join()
    mine = [e for e in seen["ann"] if e["id"] == first]
    assert mine[-1]["status"] == "succeeded" and mine[-1]["frames_done"] == 3
    assert [e["frames_done"] for e in mine] == sorted(e["frames_done"] for e in mine)
    assert {e["id"] for e in seen["ann"]} >= {first, second}
    assert not [e for e in seen["ben"] if e["id"] in (first, second)]  # not ben's
    assert {e["id"] for e in seen["root"]} >= {first, second}  # an admin sees everyone's
    # Each change once: the overlap that rereads recent changes sends none twice.
    stamps = [(e["id"], e["updated_at"]) for e in seen["ann"]]
    assert len(stamps) == len(set(stamps))


def test_batches_are_listed_with_their_combined_progress(users: dict[str, httpx.Client]) -> None:
    ben = users["ben"]
    body = {"scenes": ["die", "gnomon"], "turntable": {"frames": 2}, "renders": [SMALL]}
    made = ben.post("/v1/batches", json=body).json()
    for job in made["jobs"]:
        wait_for(ben, job["id"], ("succeeded",))
    listed = ben.get("/v1/batches").json()
    assert listed["total"] == 1
    entry = listed["items"][0]
    assert (entry["id"], entry["jobs"], entry["status"]) == (made["id"], 2, "succeeded")
    assert (entry["frames_done"], entry["frames_total"]) == (4, 4)
    assert users["ann"].get("/v1/batches").json()["total"] == 0
    assert users["root"].get("/v1/batches").json()["total"] >= 1


def test_a_frames_layers_are_its_exrs_channels_as_float32(
    users: dict[str, httpx.Client], tmp_path: Path
) -> None:
    ann = users["ann"]
    body = {
        "scene": "globe",
        "orbit": {"views": 1},
        "render": {**SMALL, "aovs": ["depth", "normal"]},
    }
    job_id = ann.post("/v1/jobs", json=body).json()["id"]
    wait_for(ann, job_id, ("succeeded",))
    listed = ann.get(f"/v1/jobs/{job_id}/frames/0/layers").json()
    assert (listed["width"], listed["height"], listed["version"]) == (32, 24, "final")
    layers = {layer["name"]: layer for layer in listed["layers"]}
    assert {n: layers[n]["channels"] for n in layers} == {
        "rgba": ["R", "G", "B", "A"], "depth": ["Z"], "normal": ["N.X", "N.Y", "N.Z"]
    }  # fmt: skip
    exr = tmp_path / "frame.exr"
    exr.write_bytes(ann.get(f"/v1/jobs/{job_id}/frames/0.exr").content)
    image = oiio.ImageBuf(str(exr))
    pixels = np.asarray(image.get_pixels(oiio.FLOAT))
    names = list(image.spec().channelnames)
    for name in ("rgba", "depth", "normal"):
        answer = ann.get(layers[name]["href"])
        assert answer.headers["content-type"] == "application/octet-stream"
        shape = (int(answer.headers["X-Arcball-Height"]), int(answer.headers["X-Arcball-Width"]))
        channels = answer.headers["X-Arcball-Channels"].split(",")
        values = np.frombuffer(answer.content, "<f4").reshape(*shape, len(channels))
        expected = pixels[..., [names.index(c) for c in channels]]
        assert np.array_equal(values, expected), name
        low, high = (float(v) for v in answer.headers["X-Arcball-Range"].split())
        assert (low, high) == (float(expected.min()), float(expected.max()))
    thumbnail = ann.get(f"/v1/jobs/{job_id}/frames/0/thumb.png")
    assert thumbnail.headers["content-type"] == "image/png"
    (tmp_path / "thumb.png").write_bytes(thumbnail.content)
    shown = oiio.ImageBuf(str(tmp_path / "thumb.png")).spec()
    assert max(shown.width, shown.height) <= 160 and shown.width / shown.height == 32 / 24
    assert ann.get(f"/v1/jobs/{job_id}/frames/0/layers/albedo").status_code == 404
    assert ann.get(f"/v1/jobs/{job_id}/frames/0/layers/..%2Fx").status_code in (404, 422)
    assert ann.get(f"/v1/jobs/{job_id}/frames/5/layers").status_code == 404
    assert users["ben"].get(f"/v1/jobs/{job_id}/frames/0/layers").status_code == 404
