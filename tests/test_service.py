"""The HTTP service for real: uvicorn on 127.0.0.1, a Dask cluster, SQLite, killed processes."""

from __future__ import annotations

import io
import json
import signal
import sys
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import imageio_ffmpeg
import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Usd

from service.usd import validation_errors

from .helpers import (
    DRAG,
    ROOT,
    Server,
    cli,
    iter_sse_events,
    sse_events,
    submit_and_wait_for_frames,
    wait_for,
)

TINY = {"width": 24, "height": 24, "spp": 1, "max_depth": 2}
BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    running = Server(tmp_path_factory.mktemp("service") / "data", "--workers", "2").start()
    yield running
    running.stop()


def test_drag_job_end_to_end(server: Server, tmp_path: Path) -> None:
    with server.client() as client:
        created = client.post("/v1/jobs", json={"drag": DRAG, "scene": "die", "render": TINY})
        assert created.status_code == 202, created.text
        job = created.json()
        assert created.headers["location"] == f"/v1/jobs/{job['id']}" and job["status"] == "queued"
        events = sse_events(client, job["id"])
        kinds = [kind for _, kind, _ in events]
        assert kinds[0] == "status" and events[-1][2]["status"] == "succeeded"
        progress = [data["frames_done"] for _, kind, data in events if kind == "progress"]
        assert progress == sorted(progress) and progress[-1] == events[-2][2].get(
            "frames_total", progress[-1]
        )
        resumed = sse_events(client, job["id"], last_event_id=events[2][0])
        assert [e[0] for e in resumed] == [e[0] for e in events[3:]]
        done = client.get(f"/v1/jobs/{job['id']}").json()
        assert done["status"] == "succeeded" and done["frames_done"] == done["frames_total"] == 22

        usd = client.get(f"/v1/jobs/{job['id']}/animation.usda")
        assert usd.status_code == 200 and usd.headers["content-type"].startswith("model/vnd.usda")
        keyframes = client.get(f"/v1/jobs/{job['id']}/keyframes.json").json()
        local = cli("keyframes", str(ROOT / "examples" / "flick-spin.json"))
        assert keyframes["frames"] == json.loads(local.stdout)["frames"]

        frames = client.get(f"/v1/jobs/{job['id']}/frames").json()
        assert [f["index"] for f in frames] == list(range(22)) and all(
            f["status"] == "done" for f in frames
        )
        exr = client.get(frames[5]["links"]["exr"])
        assert exr.status_code == 200 and exr.headers["content-type"] == "image/x-exr"
        etag = exr.headers["etag"]
        assert etag == f'"{frames[5]["exr"]}"'
        (tmp_path / "f.exr").write_bytes(exr.content)
        image = oiio.ImageInput.open(str(tmp_path / "f.exr"))
        assert image.spec().get_int_attribute("arcball:frame") == 5
        orientation = np.array(
            [float(c) for c in image.spec().get_string_attribute("arcball:orientation").split()]
        )
        image.close()
        assert np.allclose(
            np.abs(orientation @ np.array(keyframes["frames"][5]["orientation"])), 1.0, atol=1e-6
        )
        partial = client.get(frames[5]["links"]["exr"], headers={"Range": "bytes=0-3"})
        assert (
            partial.status_code == 206 and partial.content == b"\x76\x2f\x31\x01"
        )  # the EXR magic number
        png = client.get(f"/v1/jobs/{job['id']}/frames/0.png")
        assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
        previews = {"contact-sheet.png": "image/png", "preview.gif": "image/gif"}
        for name, media in {**previews, "preview.mp4": "video/mp4"}.items():
            preview = client.get(f"/v1/jobs/{job['id']}/{name}")
            assert preview.status_code == 200 and preview.headers["content-type"] == media
        (tmp_path / "preview.mp4").write_bytes(preview.content)
        assert preview.content[4:8] == b"ftyp"
        assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "preview.mp4"))[0] == 22

        archive = zipfile.ZipFile(
            io.BytesIO(client.get(f"/v1/jobs/{job['id']}/frames.zip").content)
        )
        names = archive.namelist()
        assert sum(n.startswith("frames/") for n in names) == 22 and "animation.usda" in names
        assert all(i.compress_type == zipfile.ZIP_STORED for i in archive.infolist())
        archive.extractall(tmp_path / "unzipped")
        assert (
            validation_errors(Usd.Stage.Open(str(tmp_path / "unzipped" / "animation.usda"))) == []
        )

        log = client.get(f"/v1/jobs/{job['id']}/log")
        assert log.headers["content-type"].startswith("text/plain") and "succeeded" in log.text
        listing = client.get("/v1/jobs", params={"status": "succeeded"}).json()
        assert job["id"] in [j["id"] for j in listing["items"]]


def test_cancel_then_retry_keeps_rendered_frames(server: Server) -> None:
    with server.client() as client:
        body = {
            "turntable": {"frames": 150},
            "scene": "knot",
            # Frames slow enough for more chunks than the two workers hold in flight.
            "render": {**TINY, "spp": 16, "width": 64, "height": 64},
            "priority": 90,
        }
        job = submit_and_wait_for_frames(client, body, 4)
        canceled = client.post(f"/v1/jobs/{job['id']}/cancel")
        assert canceled.status_code == 200
        final = wait_for(client, job["id"], ("canceled",))
        assert 4 <= final["frames_done"] < 150
        left = client.get(f"/v1/jobs/{job['id']}/frames").json()
        assert {f["status"] for f in left} == {"done", "pending"}  # none left running
        never_started = [f for f in left if f["status"] == "pending" and f["attempts"] == 0]
        assert never_started  # attempts count starts on a worker, not at submission
        assert client.post(f"/v1/jobs/{job['id']}/cancel").status_code == 409
        assert client.patch(f"/v1/jobs/{job['id']}", json={"priority": 10}).status_code == 409
        retried = client.post(f"/v1/jobs/{job['id']}/retry")
        assert retried.status_code == 200 and retried.json()["status"] == "queued"
        assert retried.json()["frames_done"] == final["frames_done"]  # kept
        done = wait_for(client, job["id"], ("succeeded",))
        assert done["frames_done"] == 150
        attempts = [f["attempts"] for f in client.get(f"/v1/jobs/{job['id']}/frames").json()]
        assert max(attempts) <= 2 and attempts.count(1) >= final["frames_done"]
        assert client.post(f"/v1/jobs/{job['id']}/retry").status_code == 409


def test_idempotency_and_priority(server: Server) -> None:
    with server.client() as client:
        body = {"turntable": {"frames": 2}, "scene": "gnomon", "render": TINY}
        first = client.post("/v1/jobs", json=body, headers={"Idempotency-Key": "abc-1"})
        again = client.post("/v1/jobs", json=body, headers={"Idempotency-Key": "abc-1"})
        assert (
            first.status_code == again.status_code == 202
            and first.json()["id"] == again.json()["id"]
        )
        other = client.post(
            "/v1/jobs", json={**body, "scene": "die"}, headers={"Idempotency-Key": "abc-1"}
        )
        assert other.status_code == 422 and "Idempotency-Key" in other.json()["detail"]
        assert other.json()["errors"][0]["path"] == "Idempotency-Key"
        batch = {"scenes": ["die"], "turntable": {"frames": 1}, "renders": [TINY]}
        made = client.post("/v1/batches", json=batch, headers={"Idempotency-Key": "abc-1"})
        replayed = client.post("/v1/batches", json=batch, headers={"Idempotency-Key": "abc-1"})
        assert made.status_code == replayed.status_code == 202  # a batch's keys are its own
        assert made.json()["id"] == replayed.json()["id"]
        changed = {**batch, "scenes": ["gnomon"]}
        refused = client.post("/v1/batches", json=changed, headers={"Idempotency-Key": "abc-1"})
        assert refused.status_code == 422 and "different request body" in refused.json()["detail"]
        wait_for(client, first.json()["id"], ("succeeded",))


def test_batch_of_three_turntables(server: Server) -> None:
    with server.client() as client:
        body = {"scenes": ["gnomon", "die", "globe"], "turntable": {"frames": 3}, "renders": [TINY]}
        created = client.post("/v1/batches", json=body, headers={"Idempotency-Key": "batch-1"})
        assert created.status_code == 202, created.text
        batch = created.json()
        assert created.headers["location"] == f"/v1/batches/{batch['id']}"
        assert [j["scene"] for j in batch["jobs"]] == ["gnomon", "die", "globe"]
        again = client.post("/v1/batches", json=body, headers={"Idempotency-Key": "batch-1"})
        assert again.json()["id"] == batch["id"]
        deadline = time.monotonic() + 240
        while (current := client.get(f"/v1/batches/{batch['id']}").json())["status"] != "succeeded":
            assert current["status"] in ("queued", "running") and time.monotonic() < deadline, (
                current
            )
            time.sleep(0.3)
        assert current["frames_done"] == current["frames_total"] == 9
        for job in current["jobs"]:
            assert client.get(f"/v1/jobs/{job['id']}/frames/2.exr").status_code == 200
        assert client.get("/v1/batches/0123456789abcdef").status_code == 404
        # Orbits, each with its dataset, batch as turntables do.
        orbits = {"scenes": ["die", "globe"], "orbit": {"views": 2}, "renders": [TINY],
                  "dataset": {"format": ["colmap"], "points": 5}}  # fmt: skip
        batch = client.post("/v1/batches", json=orbits).json()
        for job in batch["jobs"]:
            assert job["kind"] == "orbit"
            wait_for(client, job["id"], ("succeeded",))
            download = client.get(f"/v1/jobs/{job['id']}/dataset/colmap/images.txt")
            assert download.status_code == 200 and "frame_0001.png" in download.text


def bad_requests() -> list[tuple[str, str, dict[str, Any], int, str]]:
    """(method, path, httpx kwargs, status, text in the detail)."""
    job = {"turntable": {"frames": 2}, "scene": "die", "render": TINY}
    huge = "x" * (17 * 1024 * 1024)
    return [
        (
            "POST",
            "/v1/jobs",
            {"content": b"{not json", "headers": {"content-type": "application/json"}},
            422,
            "malformed JSON",
        ),
        (
            "POST",
            "/v1/jobs",
            {"content": b"[]", "headers": {"content-type": "application/json"}},
            422,
            "",
        ),
        (
            "POST",
            "/v1/jobs",
            {"json": {"scene": "die"}},
            422,
            "exactly one of drag, turntable, orbit and views",
        ),
        (
            "POST",
            "/v1/jobs",
            {"json": {**job, "drag": DRAG}},
            422,
            "exactly one of drag, turntable, orbit and views",
        ),
        ("POST", "/v1/jobs", {"json": {**job, "scene": "teapot"}}, 422, "unknown scene 'teapot'"),
        ("GET", "/v1/scenes/teapot/preview-mesh", {}, 404, "no scene 'teapot'"),
        (
            "GET",
            "/v1/scenes/die/preview-mesh",
            {"params": {"max_triangles": 5}},
            422,
            "max_triangles",
        ),
        ("POST", "/v1/jobs", {"json": {**job, "scene": "../../etc/passwd"}}, 422, "scene"),
        ("POST", "/v1/jobs", {"json": {**job, "render": {"width": 0}}}, 422, "render.width"),
        ("POST", "/v1/jobs", {"json": {**job, "render": {"width": -5}}}, 422, "render.width"),
        ("POST", "/v1/jobs", {"json": {**job, "render": {"width": "wide"}}}, 422, "render.width"),
        ("POST", "/v1/jobs", {"json": {**job, "render": {"width": 10**30}}}, 422, "render.width"),
        ("POST", "/v1/jobs", {"json": {**job, "render": {"spp": 0}}}, 422, "render.spp"),
        ("POST", "/v1/jobs", {"json": {**job, "render": {"spp": 10_000}}}, 422, "render.spp"),
        (
            "POST",
            "/v1/jobs",
            {"json": {**job, "render": {"preset": "ultra"}}},
            422,
            "render.preset",
        ),
        (
            "POST",
            "/v1/jobs",
            {"json": {"scene": "die", "orbit": {"elevation_deg": [50, 10]}}},
            422,
            "orbit.elevation_deg",
        ),
        (
            "POST",
            "/v1/jobs",
            {"json": {"scene": "die", "orbit": {"pattern": "cube"}}},
            422,
            "orbit.pattern",
        ),
        (
            "POST",
            "/v1/jobs",
            {"json": {"scene": "die", "orbit": {"views": 5000}}},
            422,
            "5000 frames, more than the limit of 2000",
        ),
        (
            "POST",
            "/v1/jobs",
            {"json": {**job, "render": {"sampler": "halton"}}},
            422,
            "render.sampler",
        ),
        (
            "POST",
            "/v1/jobs",
            {"json": {**job, "render": {"aovs": ["motion"]}}},
            422,
            "render.aovs[0]",
        ),
        (
            "POST",
            "/v1/jobs",
            {"json": {**job, "render": {"width": 4096, "height": 4096}}},
            422,
            "pixels",
        ),
        (
            "POST",
            "/v1/jobs",
            {"json": {**job, "turntable": {"frames": 1_000_000}}},
            422,
            "turntable.frames",
        ),
        (
            "POST",
            "/v1/jobs",
            {"json": {**job, "turntable": {"frames": 5000}}},
            422,
            "more than the limit",
        ),
        (
            "POST",
            "/v1/jobs",
            {"json": {**job, "turntable": {"axis": [0, 0, 0]}}},
            422,
            "turntable.axis",
        ),
        (
            "POST",
            "/v1/jobs",
            {
                "content": json.dumps({**job, "turntable": {"degrees": "NaN"}}).replace(
                    '"NaN"', "NaN"
                ),
                "headers": {"content-type": "application/json"},
            },
            422,
            "turntable.degrees",
        ),
        ("POST", "/v1/jobs", {"json": {**job, "priority": 101}}, 422, "priority"),
        ("POST", "/v1/jobs", {"json": {**job, "extra": 1}}, 422, "extra"),
        ("POST", "/v1/jobs", {"json": {**job, "animation": {"fps": -1}}}, 422, "animation.fps"),
        (
            "POST",
            "/v1/jobs",
            {
                "json": {
                    "drag": {**DRAG, "viewport": {"width": 0, "height": 5}},
                    "scene": "die",
                    "render": TINY,
                }
            },
            422,
            "drag.viewport.width",
        ),
        (
            "POST",
            "/v1/jobs",
            {
                "json": {
                    "drag": {**DRAG, "strokes": [{"samples": [[1, 0, 0], [0, 1, 1]]}]},
                    "scene": "die",
                }
            },
            422,
            "drag.strokes[0].samples[1][0]: time goes backwards",
        ),
        (
            "POST",
            "/v1/jobs",
            {"content": huge, "headers": {"content-type": "application/json"}},
            413,
            "larger than",
        ),
        (
            "POST",
            "/v1/jobs",
            {
                "content": iter([huge.encode()[:9_000_000], huge.encode()[:9_000_000]]),
                "headers": {"content-type": "application/json"},
            },
            413,
            "larger than",
        ),
        (
            "POST",
            "/v1/keyframes",
            {"json": {"viewport": {"width": 8, "height": 8}, "mode": "trackball"}},
            422,
            "mode",
        ),
        ("POST", "/v1/keyframes?fps=0", {"json": DRAG}, 422, "fps"),
        ("POST", "/v1/keyframes?euler=XXY", {"json": DRAG}, 422, "euler"),
        ("POST", "/v1/keyframes?interpolation=cubic", {"json": DRAG}, 422, "interpolation"),
        ("GET", "/v1/jobs/0123456789abcdef", {}, 404, "no job"),
        ("GET", "/v1/jobs/..%2f..%2fetc%2fpasswd", {}, 404, ""),
        ("GET", "/v1/jobs/..%2f..%2fetc%2fpasswd/frames/0.exr", {}, 404, ""),
        ("GET", "/v1/jobs?status=bogus", {}, 422, "status"),
        ("GET", "/v1/jobs?limit=0", {}, 422, "limit"),
        ("GET", "/v1/scenes/teapot", {}, 404, "no scene"),
        ("GET", "/v1/nothing-here", {}, 404, ""),
        ("DELETE", "/v1/jobs", {}, 405, ""),
        ("POST", "/v1/jobs/0123456789abcdef/cancel", {}, 404, "no job"),
        ("POST", "/v1/batches", {"json": {"scenes": []}}, 422, "scenes"),
        (
            "POST",
            "/v1/batches",
            {"json": {"scenes": ["die", "teapot"]}},
            422,
            "unknown scene 'teapot'",
        ),
        ("GET", "/v1/batches/nope", {}, 404, "no batch"),
    ]


def test_bad_requests_get_problem_json_and_the_server_keeps_serving(server: Server) -> None:
    cases = bad_requests()
    assert len(cases) >= 30
    with server.client() as client:
        for method, path, kwargs, status, text in cases:
            response = client.request(method, path, **kwargs)
            assert response.status_code == status, (method, path, response.text[:300])
            assert response.headers["content-type"].startswith("application/problem+json"), path
            problem = response.json()
            assert problem["status"] == status and text in problem["detail"] + json.dumps(
                problem.get("errors", [])
            ), (path, problem)
        assert client.get("/healthz").json()["status"] == "ok"
        finished = client.get("/v1/jobs", params={"limit": 200}).json()["items"]
        job = next(j for j in finished if j["status"] == "succeeded")
        for index in (-1, 99999):
            assert client.get(f"/v1/jobs/{job['id']}/frames/{index}.exr").status_code in (404, 422)


def test_openapi_documents_every_route(server: Server) -> None:
    with server.client() as client:
        spec = client.get("/openapi.json").json()
        assert client.get("/docs").status_code == 200
    paths = set(spec["paths"])
    for route in (
        "/healthz",
        "/v1/scenes",
        "/v1/scenes/{name}/preview-mesh",
        "/v1/keyframes",
        "/v1/jobs",
        "/v1/jobs/{job_id}/events",
        "/v1/jobs/{job_id}/frames.zip",
        "/v1/limits",
    ):
        assert route in paths
    render = spec["components"]["schemas"]["RenderSettings"]["properties"]
    assert render["width"]["maximum"] == 4096 and render["spp"]["minimum"] == 1


def test_server_killed_mid_job_finishes_after_restart(tmp_path: Path) -> None:
    first = Server(tmp_path / "data", "--workers", "1").start()
    try:
        with first.client() as client:
            body = {
                "turntable": {"frames": 60},
                "scene": "globe",
                "render": {**TINY, "width": 48, "height": 48, "spp": 4},
            }
            job = submit_and_wait_for_frames(client, body, 2)
    finally:
        first.stop(signal.SIGKILL)
    second = first.restarted()
    try:
        with second.client() as client:
            done = wait_for(client, job["id"], ("succeeded", "failed"))
            assert done["status"] == "succeeded" and done["frames_done"] == 60
            frames = client.get(f"/v1/jobs/{job['id']}/frames").json()
            assert all(f["status"] == "done" for f in frames)
    finally:
        second.stop()


def test_python_client_and_cli_submit(server: Server, tmp_path: Path) -> None:
    from arcball_client import ArcballClient, ProblemError

    with ArcballClient(server.url) as client:
        job = client.submit_turntable("gnomon", turntable={"frames": 2}, render=TINY)
        kinds = [event.type for event in client.events(job.id)]
        assert kinds[0] == "status" and "progress" in kinds
        assert client.job(job.id).status == "succeeded"
        written = client.download(job.id, tmp_path / "client")
        assert {p.name for p in written} >= {
            "animation.usda",
            "keyframes.json",
            "frame.0001.exr",
            "frame.0001.png",
        }
        with pytest.raises(ProblemError) as info:
            client.submit_turntable("teapot")
        assert info.value.status == 422 and "teapot" in info.value.detail
    example = str(ROOT / "examples" / "slow-stroke.json")
    args = [
        "--server",
        server.url,
        "--scene",
        "die",
        "--width",
        "24",
        "--height",
        "24",
        "--spp",
        "1",
    ]
    result = cli("submit", example, *args, "--download", str(tmp_path / "cli"))
    assert result.returncode == 0, result.stderr
    assert (
        "succeeded" in result.stdout
        and len(list((tmp_path / "cli" / "frames").glob("*.exr"))) == 36
    )
    listing = cli("jobs", "--server", server.url)
    assert listing.returncode == 0 and "succeeded" in listing.stdout
    refused = cli("submit", example, "--server", server.url, "--scene", "teapot")
    assert (
        refused.returncode == 2
        and "unknown scene 'teapot'" in refused.stderr
        and "Traceback" not in refused.stderr
    )


def test_catalog_routes_and_priority(server: Server) -> None:
    with server.client() as client:
        health = client.get("/healthz").json()
        assert health["status"] == "ok" and health["workers"] == 2
        limits = client.get("/v1/limits").json()
        assert limits["max_samples"] == 200_000 and limits["max_body_bytes"] == 16 * 1024 * 1024
        scenes = client.get("/v1/scenes").json()
        assert {s["name"] for s in scenes} == {"gnomon", "die", "knot", "globe", "boulder"}
        die = client.get("/v1/scenes/die").json()
        assert die["triangles"] == 390 and die["bounds"]["max"][0] > 0.4
        document = client.post(
            "/v1/keyframes", params={"euler": "YXZ", "matrix": True}, json=DRAG
        ).json()
        local = cli(
            "keyframes", str(ROOT / "examples" / "flick-spin.json"), "--euler", "YXZ", "--matrix"
        )
        assert document == json.loads(local.stdout)
        loop = (ROOT / "examples" / "closed-loop.json").read_text()
        analysis = client.post(
            "/v1/analysis", content=loop, headers={"content-type": "application/json"}
        )
        local = cli("analyze", str(ROOT / "examples" / "closed-loop.json"))
        assert analysis.status_code == 200 and analysis.json() == json.loads(local.stdout)
        page = client.post(
            "/v1/analysis/report", content=loop, headers={"content-type": "application/json"}
        )
        assert page.headers["content-type"].startswith("text/html") and page.text.count("<svg") == 3
        backwards = {**DRAG, "strokes": [{"samples": [[1.0, 10, 10], [0.5, 20, 20]]}]}
        refused = client.post("/v1/analysis", json=backwards)
        assert refused.status_code == 422 and "time goes backwards" in refused.text
        blocker = client.post(
            "/v1/jobs",
            json={
                "turntable": {"frames": 40},
                "scene": "knot",
                "render": {**TINY, "width": 48, "height": 48, "spp": 4},
            },
        ).json()
        waiting = client.post(
            "/v1/jobs",
            json={"turntable": {"frames": 2}, "scene": "die", "render": TINY, "priority": 5},
        ).json()
        changed = client.patch(f"/v1/jobs/{waiting['id']}", json={"priority": 99})
        assert changed.status_code == 200 and changed.json()["priority"] == 99
        assert client.patch(f"/v1/jobs/{waiting['id']}", json={"priority": 101}).status_code == 422
        for job in (blocker, waiting):
            wait_for(client, job["id"], ("succeeded",))


def test_a_preset_fills_what_a_job_does_not_say(server: Server) -> None:
    with server.client() as client:
        presets = {p["name"]: p for p in client.get("/v1/presets").json()}
        assert [name for name, p in presets.items() if p["default"]] == ["preview"]
        assert presets["draft"] == {
            "name": "draft", "default": False, "spp": 8, "max_depth": 4, "denoise": True,
            "noise": None,
        }  # fmt: skip
        turntable = {"turntable": {"frames": 1}, "scene": "die"}
        size = {"width": 16, "height": 16}
        renders = {
            48: size,  # the default preset
            8: {**size, "preset": "draft"},
            16: {**size, "preset": "final", "spp": 16, "noise": None},  # exactly 16
        }
        jobs = {
            spp: client.post("/v1/jobs", json={**turntable, "render": render}).json()
            for spp, render in renders.items()
        }
        for spp, job in jobs.items():
            wait_for(client, job["id"], ("succeeded",))
            (frame,) = client.get(f"/v1/jobs/{job['id']}/frames").json()
            assert (frame["spp"], frame["noise"]) == (spp, None)


def test_a_progressive_job_serves_drafts_until_its_final_frames(server: Server) -> None:
    def stored(digest: str) -> bool:
        return any((server.data_dir / "artifacts").rglob(f"*{digest}*"))

    with server.client() as client:
        # Finals slow enough that the drafts are seen first; cancelled once one is final.
        slow = {
            "turntable": {"frames": 4},
            "scene": "knot",
            "render": {"width": 64, "height": 64, "spp": 1024},
            "progressive": True,
            "priority": 95,
        }
        job = client.post("/v1/jobs", json=slow).json()
        for _, kind, data in iter_sse_events(client, job["id"]):
            if kind == "draft" and data["drafts_done"] == 4:
                break
            assert kind != "progress", "a final frame came before the drafts"
        drafts = client.get(f"/v1/jobs/{job['id']}/frames").json()
        last = drafts[-1]
        assert (last["version"], last["spp"], last["status"]) == ("draft", 8, "pending")
        download = client.get(f"/v1/jobs/{job['id']}/frames/3.png")
        assert (
            download.status_code == 200 and download.headers["x-arcball-frame-version"] == "draft"
        )
        assert download.headers["etag"] == f'"{last["png"]}"'
        while client.get(f"/v1/jobs/{job['id']}").json()["frames_done"] < 1:
            time.sleep(0.1)
        client.post(f"/v1/jobs/{job['id']}/cancel")
        wait_for(client, job["id"], ("canceled",))
        after = client.get(f"/v1/jobs/{job['id']}/frames").json()
        for before, now in zip(drafts, after, strict=True):
            if now["status"] == "done":  # the final replaced the draft, whose files went
                assert now["version"] == "final" and now["spp"] == 1024
                assert not stored(before["exr"]) and stored(now["exr"])
            else:  # a cancelled job keeps its drafts
                assert now["version"] == "draft" and now["exr"] == before["exr"]

        quick = {"turntable": {"frames": 2}, "scene": "die", "render": TINY, "progressive": True}
        done = client.post("/v1/jobs", json=quick).json()
        wait_for(client, done["id"], ("succeeded",))
        events = sse_events(client, done["id"])
        finals = {data["frame"]: seq for seq, kind, data in events if kind == "progress"}
        drafts = {data["frame"]: seq for seq, kind, data in events if kind == "draft"}
        assert sorted(finals) == [0, 1]
        # A draft that comes after its final frame (the two ran side by side) is dropped.
        assert all(seq < finals[index] for index, seq in drafts.items())
        frames = client.get(f"/v1/jobs/{done['id']}/frames").json()
        assert [f["version"] for f in frames] == ["final", "final"]
        served = client.get(f"/v1/jobs/{done['id']}/frames/1.exr")
        assert served.headers["x-arcball-frame-version"] == "final"


def test_an_orbit_job_moves_the_camera_around_the_still_model(
    server: Server, tmp_path: Path
) -> None:
    with server.client() as client:
        orbit = {"pattern": "ring", "views": 4, "elevation_deg": [30, 30]}
        body = {"orbit": orbit, "scene": "die", "render": {**TINY, "width": 32, "height": 32}}
        job = client.post("/v1/jobs", json=body).json()
        assert job["kind"] == "orbit"
        assert wait_for(client, job["id"], ("succeeded",))["frames_total"] == 4
        document = client.get(f"/v1/jobs/{job['id']}/keyframes.json").json()
        directions = np.array(document["directions"])
        assert document["orbit"]["pattern"] == "ring" and directions.shape == (4, 3)
        eyes = []
        for index in range(4):
            (tmp_path / "f.exr").write_bytes(
                client.get(f"/v1/jobs/{job['id']}/frames/{index}.exr").content
            )
            spec = oiio.ImageInput.open(str(tmp_path / "f.exr")).spec()
            world_to_camera = np.array(spec.getattribute("worldToCamera")).reshape(4, 4).T
            eyes.append(np.linalg.inv(world_to_camera)[:3, 3])
            orientation = spec.get_string_attribute("arcball:orientation")
            assert orientation == "1 0 0 0"  # the model stays still
        offsets = np.array(eyes) / np.linalg.norm(eyes, axis=1, keepdims=True)
        # The die is centred at the origin: each camera sits along its view's direction.
        assert np.allclose(offsets, directions, atol=1e-6)
        usd = client.get(f"/v1/jobs/{job['id']}/animation.usda").text
        assert "OrbitCamera" in usd and "one camera time sample per view" in usd
        assert client.get(f"/v1/jobs/{job['id']}/dataset.zip").status_code == 404  # none asked


def test_a_job_exports_its_views_as_a_dataset(server: Server) -> None:
    with server.client() as client:
        body = {
            "orbit": {"pattern": "fibonacci", "views": 5},
            "scene": "gnomon",
            "render": {**TINY, "width": 32, "height": 32},
            "dataset": {"format": ["nerfstudio", "colmap"], "points": 100, "seed": 2, "flow": True},
        }
        job = client.post("/v1/jobs", json=body).json()
        wait_for(client, job["id"], ("succeeded",))
        download = client.get(f"/v1/jobs/{job['id']}/dataset.zip")
        assert download.headers["content-type"] == "application/zip"
        archive = zipfile.ZipFile(io.BytesIO(download.content))
        names = set(archive.namelist())
        assert {"transforms.json", "points3D.ply", "colmap/images.txt"} <= names
        assert not any(n.startswith("transforms_") for n in names)  # not asked for
        transforms = json.loads(archive.read("transforms.json"))
        assert len(transforms["frames"]) == 5 and transforms["w"] == 32
        keyframes = client.get(f"/v1/jobs/{job['id']}/keyframes.json").json()
        for frame, direction in zip(transforms["frames"], keyframes["directions"], strict=True):
            backward = np.array(frame["transform_matrix"])[:3, 2]
            assert np.allclose(backward, direction, atol=1e-6)  # each looks back at the model
        assert archive.read("masks/frame_0000.png")[:4] == b"\x89PNG"
        one = client.get(f"/v1/jobs/{job['id']}/dataset/depth/frame_0001.exr")
        assert one.headers["content-type"] == "image/x-exr"
        assert one.content == archive.read("depth/frame_0001.exr")  # the files one by one too
        missing = client.get(f"/v1/jobs/{job['id']}/dataset/depth/frame_0099.exr")
        assert missing.status_code == 404 and "no file 'depth/frame_0099.exr'" in missing.text
        assert transforms["depth_unit_scale_factor"] == 0.001  # depth and normals by default
        assert {"depth/frame_0004.png", "depth/frame_0004.exr", "normals/frame_0004.png"} <= names
        assert {"instances/frame_0004.png", "nocs/frame_0004.png", "instances.json"} <= names
        assert {"instance_file_path", "nocs_file_path"} <= set(transforms["frames"][0])
        assert "semantics.json" not in names  # the gnomon has no labels, and none were given
        assert {"flow/forward_0000.flo", "flow/backward_0004.flo", "flow/forward_0003.png"} <= names
        assert archive.read("flow/forward_0000.flo")[:4] == b"PIEH"
        # A turntable with a dataset moves the camera, not the model: its views export too.
        turn = {**body, "turntable": {"frames": 3, "degrees": 90}, "orbit": None}
        turn["dataset"] = {"format": ["nerfstudio"], "points": 10, "normals": False}
        job = client.post("/v1/jobs", json=turn).json()
        wait_for(client, job["id"], ("succeeded",))
        download = client.get(f"/v1/jobs/{job['id']}/dataset.zip")
        archive = zipfile.ZipFile(io.BytesIO(download.content))
        frames = json.loads(archive.read("transforms.json"))["frames"]
        eyes = np.array([np.array(f["transform_matrix"])[:3, 3] for f in frames])
        assert "depth_file_path" in frames[0] and "normal_file_path" not in frames[0]
        assert np.allclose(np.linalg.norm(eyes, axis=1), np.linalg.norm(eyes[0]))
        assert np.allclose(eyes[:, 1], eyes[0, 1]) and not np.allclose(eyes[0], eyes[2])  # about Y
        bad = {**body, "dataset": {"split": [0.5, 0.5, 0.5]}}
        refused = client.post("/v1/jobs", json=bad)
        assert refused.status_code == 422 and "dataset.split" in refused.text


def exr_pixels(content: bytes, folder: Path, name: str) -> np.ndarray:
    (folder / name).write_bytes(content)
    return np.asarray(oiio.ImageBuf(str(folder / name)).get_pixels(oiio.FLOAT))


def test_given_cameras_render_a_datasets_views_again(server: Server, tmp_path: Path) -> None:
    """An orbit's dataset, rendered again from its transforms.json and from its COLMAP text,
    gives the orbit's frames (the same seeds: within rounding); bad cameras get 422."""
    settings = {"spp": 1, "max_depth": 2}
    with server.client() as client:
        body = {"orbit": {"views": 3}, "scene": "gnomon", "dataset": {"format": ["nerfstudio", "colmap"], "points": 10},
                "render": {**settings, "width": 32, "height": 24}}  # fmt: skip
        orbit = wait_for(client, client.post("/v1/jobs", json=body).json()["id"], ("succeeded",))
        archive = zipfile.ZipFile(
            io.BytesIO(client.get(f"/v1/jobs/{orbit['id']}/dataset.zip").content)
        )
        colmap = {n: archive.read(f"colmap/{n}.txt").decode() for n in ("cameras", "images")}
        for views in (
            {"nerfstudio": json.loads(archive.read("transforms.json"))},
            {"colmap": colmap},
        ):
            created = client.post(
                "/v1/jobs", json={"views": views, "scene": "gnomon", "render": settings}
            )
            assert created.status_code == 202, created.text
            job = wait_for(client, created.json()["id"], ("succeeded", "failed"))
            assert (
                job["status"] == "succeeded" and job["kind"] == "views" and job["frames_total"] == 3
            )
            for n in range(3):
                pair = [exr_pixels(client.get(f"/v1/jobs/{j['id']}/frames/{n}.exr").content, tmp_path, f"{j['id']}.exr")
                        for j in (orbit, job)]  # fmt: skip
                first, second = (p[..., :4] for p in pair)  # the orbit has its dataset's AOVs too
                assert second.shape == (24, 32, 4) and np.abs(first - second).max() < 0.01
        rotated = {
            "w": 32,
            "h": 24,
            "fl_x": 20.0,
            "frames": [
                {"transform_matrix": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}
            ],
        }
        for views, field in (
            ({"nerfstudio": rotated}, "views.nerfstudio.frames[0].transform_matrix"),
            ({"nerfstudio": {**rotated, "fl_x": 0}}, "views.nerfstudio.fl_x"),
            ({"colmap": {"cameras": "1 PINHOLE 8 8", "images": ""}}, "views"),
        ):
            refused = client.post("/v1/jobs", json={"views": views, "scene": "gnomon"})
            assert refused.status_code == 422 and field in refused.text, refused.text
        wide = {"views": {"nerfstudio": {**rotated, "frames": [{"transform_matrix": np.eye(4).tolist()}]}},
                "scene": "gnomon", "render": {"width": 32, "height": 32}}  # fmt: skip
        refused = client.post("/v1/jobs", json=wide)
        assert refused.status_code == 422 and "not the cameras' aspect" in refused.text


def test_a_drag_job_compares_its_mappings_one_row_each(server: Server, tmp_path: Path) -> None:
    with server.client() as client:
        body = {"drag": DRAG, "scene": "gnomon", "render": TINY, "compare_modes": True}
        job = client.post("/v1/jobs", json=body).json()
        wait_for(client, job["id"], ("succeeded",))
        sheet = client.get(f"/v1/jobs/{job['id']}/compare-modes.png")
        assert sheet.headers["content-type"] == "image/png"
        (tmp_path / "compare.png").write_bytes(sheet.content)
        pixels = np.asarray(oiio.ImageBuf(str(tmp_path / "compare.png")).get_pixels(oiio.UINT8))
        frames = len(client.get(f"/v1/jobs/{job['id']}/frames").json())
        columns, label = min(frames, 8), 14  # TINY's 24 px tiles, each under its label
        assert pixels.shape[:2] == (4 * (24 + label), columns * 24)
        rows = [pixels[r * (24 + label) + label : (r + 1) * (24 + label)] for r in range(4)]
        last = [row[:, -24:].astype(int) for row in rows]  # where the drag has taken each
        assert np.abs(last[0] - last[1]).max() > 40  # shoemake and sphere end apart
        refused = client.post("/v1/jobs", json={**body, "drag": None, "turntable": {}})
        assert refused.status_code == 422 and "compare_modes" in refused.text
