"""Uploaded models through the real server: every format to frames, normalisation, lifecycle."""

from __future__ import annotations

import json
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import OpenImageIO as oiio
import pytest
from arcball_client import ArcballClient
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade
from scipy.ndimage import distance_transform_edt

from tests.helpers import Server, cli, wait_for
from tests.modelfiles import COLORS, FILES

# Uploads over 2 MiB are refused: the tests of that limit need not send much.
UPLOAD_LIMIT = 2 * 1024 * 1024


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    folder = tmp_path_factory.mktemp("assets")
    limits = folder / "limits.json"
    limits.write_text(json.dumps({"max_upload_bytes": UPLOAD_LIMIT}))
    running = Server(folder / "data", "--workers", "1", "--limits", str(limits)).start()
    yield running
    running.stop()


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("models")
    return {name: build(folder / name) for name, build in FILES.items()}


def upload(client: httpx.Client, path: Path, **params: Any) -> httpx.Response:
    return client.post(
        "/v1/assets",
        content=path.read_bytes(),
        params={"name": path.name, **params},
        headers={"Content-Type": "application/octet-stream"},
    )


def render_first_frame(client: httpx.Client, scene: str, size: int, **job: Any) -> np.ndarray:
    """Frame 0 (the model at rest) of a one-frame turntable, as RGBA, shape (size, size, 4)."""
    body = {
        "scene": scene,
        "turntable": {"frames": 1},
        "render": {"width": size, "height": size, "spp": 4},
        **job,
    }
    response = client.post("/v1/jobs", json=body)
    assert response.status_code == 202, response.text
    job_id = response.json()["id"]
    finished = wait_for(client, job_id, ("succeeded", "failed"))
    assert finished["status"] == "succeeded", finished["error"]
    exr = client.get(f"/v1/jobs/{job_id}/frames/0.exr")
    assert exr.status_code == 200
    with tempfile.NamedTemporaryFile(suffix=".exr") as file:
        file.write(exr.content)
        file.flush()
        pixels = oiio.ImageBuf(file.name).get_pixels(oiio.FLOAT)
    return np.asarray(pixels)


def assert_framed(rgba: np.ndarray, tolerance_px: float = 3.0) -> np.ndarray:
    """The model is in view, whole, its box centred; returns the covered pixels' mask."""
    covered = rgba[..., 3] > 0.5
    size = covered.shape[0]
    assert covered.mean() > 0.02, "the model is not in the frame"
    edges = np.concatenate([covered[0], covered[-1], covered[:, 0], covered[:, -1]])
    assert not edges.any(), "the model is clipped by the frame's edge"
    rows, cols = np.nonzero(covered)
    middle = (size - 1) / 2
    assert abs((cols.min() + cols.max()) / 2 - middle) <= tolerance_px
    assert abs((rows.min() + rows.max()) / 2 - middle) <= tolerance_px
    return covered


@pytest.mark.parametrize("name", list(FILES))
def test_every_format_goes_from_upload_to_preview_to_frames(
    server: Server, models: dict[str, Path], name: str
) -> None:
    with server.client() as client:
        response = upload(client, models[name])
        assert response.status_code in (200, 201), response.text
        asset = response.json()
        assert response.headers["Location"] == f"/v1/assets/{asset['id']}"
        assert asset["scene"] == f"asset:{asset['id']}"
        assert asset["triangles"] == 24
        # Every file holds the same L: 0.5 × 0.6 × 0.2 m once normalised.
        size = np.subtract(asset["bounds"]["max"], asset["bounds"]["min"])
        np.testing.assert_allclose(size, [0.5, 0.6, 0.2], atol=1e-5)
        preview = client.get(asset["links"]["preview_mesh"])
        assert preview.status_code == 200
        assert preview.json()["scene"] == asset["scene"]
        assert sum(len(p["triangles"]) for p in preview.json()["parts"]) // 3 >= 12
        rgba = render_first_frame(client, asset["scene"], 64)
    covered = assert_framed(rgba)
    color = rgba[covered][:, :3].mean(axis=0)
    channel = COLORS[name]
    if channel is None:
        assert color.max() < 1.3 * color.min(), f"{name}: {color} is not grey"
    else:
        others = np.delete(color, channel)
        assert color[channel] > 1.5 * others.max(), f"{name}: {color} lost its base colour"


def test_a_zup_centimetre_model_renders_as_the_same_model_in_yup_metres(
    server: Server, models: dict[str, Path]
) -> None:
    with server.client() as client:
        zup = upload(client, models["zup-cm.zip"]).json()
        yup = upload(client, models["yup.zip"]).json()
        assert (zup["up_axis"], zup["meters_per_unit"]) == ("Z", 0.01)
        np.testing.assert_allclose(zup["bounds"]["min"], yup["bounds"]["min"], atol=1e-5)
        np.testing.assert_allclose(zup["bounds"]["max"], yup["bounds"]["max"], atol=1e-5)
        masks = [assert_framed(render_first_frame(client, a["scene"], 128)) for a in (zup, yup)]
    for mask, other in (masks, masks[::-1]):
        # Each pixel of one silhouette lies within 2 px of the other.
        assert distance_transform_edt(~other)[mask].max() <= 2.0


def test_pivot_origin_turns_the_model_about_its_own_origin(
    server: Server, models: dict[str, Path]
) -> None:
    with server.client() as client:
        asset = upload(client, models["textured.glb"]).json()
        rgba = render_first_frame(client, asset["scene"], 64, pivot="origin")
    covered = rgba[..., 3] > 0.5
    rows, cols = np.nonzero(covered)
    # The L sits at +x, +y of its origin, which the camera now looks at.
    assert cols.mean() > 36 and rows.mean() < 28


def test_the_same_bytes_give_the_same_asset_and_the_lifecycle_holds(
    server: Server, models: dict[str, Path]
) -> None:
    with server.client() as client:
        first = upload(client, models["part.stl"])
        again = upload(client, models["part.stl"])
        assert again.status_code == 200
        assert again.json()["id"] == first.json()["id"]
        asset = again.json()
        listed = client.get("/v1/assets").json()
        assert asset["id"] in [a["id"] for a in listed["items"]]
        assert client.get(f"/v1/assets/{asset['id']}").json() == asset
        # A job that is still running holds the asset.
        busy = client.post(
            "/v1/jobs",
            json={
                "scene": asset["scene"],
                "turntable": {"frames": 200},
                "render": {"width": 64, "height": 64, "spp": 16},
            },
        ).json()
        while client.get(f"/v1/jobs/{busy['id']}").json()["frames_total"] == 0:
            time.sleep(0.1)  # prepared: it has copied the model
        held = client.delete(f"/v1/assets/{asset['id']}")
        assert held.status_code == 409
        assert "use it" in held.json()["detail"]
        client.post(f"/v1/jobs/{busy['id']}/cancel")
        wait_for(client, busy["id"], ("canceled", "succeeded", "failed"))
        assert client.delete(f"/v1/assets/{asset['id']}").status_code == 204
        assert client.get(f"/v1/assets/{asset['id']}").status_code == 404
        gone = client.post("/v1/jobs", json={"scene": asset["scene"], "turntable": {"frames": 1}})
        assert gone.status_code == 422
        assert "no asset" in gone.text and "scene" in gone.text
        # The finished job keeps its own copy of the model.
        assert client.get(f"/v1/jobs/{busy['id']}/animation.usda").status_code == 200


def test_a_batch_turns_shipped_scenes_and_uploads_together(
    server: Server, models: dict[str, Path]
) -> None:
    with server.client() as client:
        asset = upload(client, models["sublayer.zip"]).json()
        body = {
            "scenes": ["die", asset["scene"]],
            "turntable": {"frames": 2},
            "renders": [{"width": 24, "height": 24, "spp": 1}],
        }
        batch = client.post("/v1/batches", json=body).json()
        for job in batch["jobs"]:
            assert wait_for(client, job["id"], ("succeeded", "failed"))["status"] == "succeeded"
        assert [j["scene"] for j in batch["jobs"]] == body["scenes"]
        unknown = client.post("/v1/batches", json={**body, "scenes": ["die", "asset:" + "e" * 64]})
    assert unknown.status_code == 422
    assert "scenes[1]" in unknown.text


def test_multipart_uploads_and_content_types_name_the_format(
    server: Server, models: dict[str, Path]
) -> None:
    glb = models["textured.glb"].read_bytes()
    with server.client() as client:
        known = upload(client, models["textured.glb"]).json()
        client.delete(f"/v1/assets/{known['id']}")  # so that the form's name is recorded
        form = client.post("/v1/assets", files={"file": ("model.glb", glb, "model/gltf-binary")})
        typed = client.post(
            "/v1/assets", content=glb, headers={"Content-Type": "model/gltf-binary"}
        )
        unnamed = client.post(
            "/v1/assets", content=glb, headers={"Content-Type": "application/octet-stream"}
        )
    assert form.status_code == 201, form.text
    assert form.json()["name"] == "model.glb"
    assert typed.json()["id"] == form.json()["id"]
    assert unnamed.status_code == 415
    assert "cannot tell its format" in unnamed.json()["detail"]


def test_uploads_and_assets_are_documented_in_openapi(server: Server) -> None:
    with server.client() as client:
        schema = client.get("/openapi.json").json()
    post = schema["paths"]["/v1/assets"]["post"]
    assert {"model/gltf-binary", "multipart/form-data", "application/octet-stream"} <= set(
        post["requestBody"]["content"]
    )
    assert {"201", "413", "415", "422"} <= set(post["responses"])
    assert "/v1/assets/{asset_id}/preview-mesh" in schema["paths"]
    assert "409" in schema["paths"]["/v1/assets/{asset_id}"]["delete"]["responses"]


def test_the_client_and_the_cli_upload_and_render_a_model(
    server: Server, models: dict[str, Path]
) -> None:
    with ArcballClient(server.url) as client:
        asset = client.upload_asset(models["colored.ply"], up_axis="Z", meters_per_unit=0.5)
        # Read as Z up in half metres: the L's 0.6 m height (its y) now lies along −z, halved.
        size = np.subtract(asset.bounds.max, asset.bounds.min)
        np.testing.assert_allclose(size, [0.25, 0.1, 0.3], atol=1e-5)
        assert asset.id in [a.id for a in client.assets().items]
    uploaded = cli("upload", str(models["part.stl"]), "--server", server.url)
    assert uploaded.returncode == 0, uploaded.stderr
    assert json.loads(uploaded.stdout)["scene"].startswith("asset:")
    assert "STL carries no units" in uploaded.stderr
    submitted = cli(
        "submit",
        "--model",
        str(models["textured.glb"]),
        "--turntable",
        "2",
        "--width",
        "32",
        "--height",
        "32",
        "--spp",
        "2",
        "--wait",
        "--server",
        server.url,
    )
    assert submitted.returncode == 0, submitted.stderr
    assert "uploaded textured.glb as asset:" in submitted.stderr
    assert "succeeded (2/2 frames)" in submitted.stdout
    listed = cli("assets", "--server", server.url)
    assert listed.stdout.count("asset:") >= 2
    refused = cli("upload", str(models["textured.glb"]), "--up-axis", "X", "--server", server.url)
    assert refused.returncode != 0
    assert "up_axis" in refused.stderr


def test_the_units_matrix_is_a_scaled_quarter_turn_about_x() -> None:
    """Two representations agree: the wrapper's matrix and scipy's rotation of −90° about X."""
    from scipy.spatial.transform import Rotation

    from service.assets import units_matrix

    matrix = units_matrix("Z", 0.01)
    expected = 0.01 * Rotation.from_euler("x", -90, degrees=True).as_matrix()
    np.testing.assert_allclose(matrix[:3, :3], expected, atol=1e-15)
    np.testing.assert_allclose(matrix[:3, 3], 0.0)
    np.testing.assert_allclose(units_matrix("Y", 2.0), np.diag([2.0, 2.0, 2.0, 1.0]))


INSTANCED = """#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
class "Prototype"
{
    def Mesh "Tri"
    {
        point3f[] points = [(0, 0, 0), (0.3, 0, 0), (0, 0.3, 0)]
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
    }
}
def Xform "Left" (
    instanceable = true
    inherits = </Prototype>
)
{
    double3 xformOp:translate.timeSamples = { 0: (-0.5, 0, 0), 10: (-0.9, 0, 0) }
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Xform "Right" (
    instanceable = true
    inherits = </Prototype>
)
{
    double3 xformOp:translate = (0.5, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def PointInstancer "Scatter" {}
"""


def test_instances_several_roots_and_time_samples_are_all_framed(tmp_path: Path) -> None:
    """In process: no defaultPrim, two instanced roots, a time-sampled transform."""
    from service.assets import IngestLimits, as_rendered, asset_scene, ingest
    from service.usd.preview import preview_mesh

    source = tmp_path / "instanced.usda"
    source.write_text(INSTANCED)
    work = tmp_path / "work"
    work.mkdir()
    asset = ingest(source, source.name, "usda", work, IngestLimits())
    assert asset.triangles == 2  # both instances, through their proxies
    notes = " ".join(asset.warnings)
    assert "no defaultPrim: all 3 root prims are used" in notes
    assert "time samples in the file are ignored" in notes
    assert "point instancers are not rendered" in notes
    # Held at the first sample: the left triangle starts at x = −0.5.
    np.testing.assert_allclose(asset.lower, [-0.5, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(asset.upper, [0.8, 0.3, 0.0], atol=1e-6)
    with as_rendered(asset_scene(asset.folder, "instanced")) as scene:
        parts = preview_mesh(scene).parts
    assert len(parts) == 2 and all(part.moving for part in parts)


def test_what_the_renderer_skips_is_in_the_assets_warnings_and_the_jobs_log(
    server: Server, tmp_path: Path
) -> None:
    layer = tmp_path / "normal-mapped.usda"
    stage = Usd.Stage.CreateNew(str(layer))
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.Cube.Define(stage, "/Model/Box")
    material = UsdShade.Material.Define(stage, "/Model/Look")
    shader = UsdShade.Shader.Define(stage, "/Model/Look/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("normal", Sdf.ValueTypeNames.Normal3f).Set(Gf.Vec3f(0.0, 0.0, 1.0))
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(stage.GetPrimAtPath("/Model/Box")).Bind(material)
    stage.SetDefaultPrim(stage.GetPrimAtPath("/Model"))
    stage.GetRootLayer().Save()
    with server.client() as client:
        asset = upload(client, layer).json()
        skipped = [w for w in asset["warnings"] if w.startswith("renderer:")]
        assert any("inputs:normal is not translated" in w for w in skipped), asset["warnings"]
        job = client.post(
            "/v1/jobs",
            json={
                "scene": asset["scene"],
                "turntable": {"frames": 1},
                "render": {"width": 16, "height": 16, "spp": 1},
            },
        ).json()
        wait_for(client, job["id"], ("succeeded",))
        log = client.get(f"/v1/jobs/{job['id']}/log").text
    assert "warning" in log and "inputs:normal is not translated" in log
