"""Given cameras: a dataset rendered again from its own transforms.json and COLMAP files equals
its images; COLMAP's own reader (pycolmap) reads what we write; every view's lens is its own;
cameras that cannot be rendered are refused, naming the field."""

from __future__ import annotations

import base64
import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Usd
from pydantic import ValidationError

from service.datasets import (
    colmap_binary_views,
    colmap_text_views,
    export_dataset,
    read_frame_camera,
)
from service.datasets.images import OPAQUE
from service.jobs.cameras import ViewsSpec
from service.motion.orbits import orbit_directions, orbit_poses
from service.render import FrameRenderer, RenderOptions, render_animation
from service.usd import read_animation, resolve_scene, write_orbit, write_views

from .helpers import cli

WIDTH, HEIGHT, VIEWS = 64, 48, 6
RENDER = ["--spp", "8", "--max-depth", "3", "--aov", "depth"]


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An orbit of the gnomon at 64×48 with depth, and its dataset in ``dataset/``."""
    folder = tmp_path_factory.mktemp("views")
    directions = orbit_directions("fibonacci", VIEWS, elevation_deg=(-40.0, 60.0))
    usd = write_orbit(directions, resolve_scene("gnomon"), folder / "animation.usda").path
    options = RenderOptions(width=WIDTH, height=HEIGHT, spp=8, max_depth=3, aovs=("depth",))
    render_animation(Usd.Stage.Open(str(usd)), folder / "frames", options)
    export_dataset(folder / "frames", usd, folder / "dataset", points=500, seed=1)
    return folder


def rgba(path: Path) -> np.ndarray:
    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT))[..., :4]


@pytest.mark.parametrize("source", ["transforms.json", "colmap", "sparse/0"])
def test_a_dataset_rendered_again_from_its_own_cameras_equals_its_images(
    exported: Path, tmp_path: Path, source: str
) -> None:
    """nerfstudio's cameras, COLMAP's text and COLMAP's binary: the same views, the same
    frames (the same seeds, so within rounding, far inside the noise)."""
    again = cli("views", str(exported / "dataset" / source), "--scene", "gnomon",
                "-o", str(tmp_path), *RENDER)  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert f"({VIEWS} views of scene gnomon)" in again.stdout
    for n in range(VIEWS):
        first = rgba(exported / "frames" / f"frame.{n:04d}.exr")
        second = rgba(tmp_path / "frames" / f"frame.{n:04d}.exr")
        assert second.shape == (HEIGHT, WIDTH, 4)
        noise = float(np.std(first[..., :3]))
        assert float(np.sqrt(np.mean((first - second) ** 2))) < 0.02 * noise + 1e-3, n
        camera, original = (read_frame_camera(d / f"frame.{n:04d}.exr")
                            for d in (tmp_path / "frames", exported / "frames"))  # fmt: skip
        assert np.allclose(camera.camera_to_world, original.camera_to_world, atol=1e-6)
        assert camera.fov_x_deg == pytest.approx(original.fov_x_deg, abs=1e-6)


def test_pycolmap_reads_the_text_and_binary_models_and_the_points_project_inside_the_masks(
    exported: Path,
) -> None:
    """Read by COLMAP's own reader, in its own process (pycolmap's zlib, loaded beside
    Pillow's, corrupts Pillow's PNG writes)."""
    script = """
import json, sys, numpy as np, pycolmap
out = {}
for name in ("colmap", "sparse/0"):
    model = pycolmap.Reconstruction()
    (model.read_text if name == "colmap" else model.read_binary)(sys.argv[1] + "/" + name)
    images = []
    for image in sorted(model.images.values(), key=lambda i: i.name):
        camera = model.cameras[image.camera_id]
        images.append({"name": image.name, "model": camera.model.name,
                       "size": [camera.width, camera.height],
                       "K": camera.calibration_matrix().tolist(),
                       "cam_from_world": image.cam_from_world().matrix().tolist()})
    points = [p.xyz.tolist() + p.color.tolist() for p in model.points3D.values()]
    out[name] = {"images": images, "points": points}
print(json.dumps(out))
"""
    read = subprocess.run([sys.executable, "-c", script, str(exported / "dataset")],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert read.returncode == 0, read.stderr
    models = json.loads(read.stdout)
    text, binary = models["colmap"], models["sparse/0"]
    assert [i["name"] for i in text["images"]] == [f"frame_{n:04d}.png" for n in range(VIEWS)]
    for a, b in zip(text["images"], binary["images"], strict=True):
        assert a["model"] == b["model"] == "PINHOLE" and a["size"] == b["size"] == [WIDTH, HEIGHT]
        assert np.allclose(a["K"], b["K"]) and np.allclose(a["cam_from_world"], b["cam_from_world"])
    points = np.array(binary["points"])
    assert len(points) == 500 and np.allclose(np.array(text["points"])[:, :3], points[:, :3])
    assert (points[:, 3:] != 128).any(axis=1).mean() > 0.5  # coloured from the views that see them
    for image in binary["images"]:
        k, pose = np.array(image["K"]), np.array(image["cam_from_world"])
        local = points[:, :3] @ pose[:, :3].T + pose[:, 3]
        u, v = (local @ k.T)[:, :2].T / local[:, 2]
        mask = rgba(exported / "dataset" / "masks" / image["name"])[..., 0]
        inside = (u >= 0) & (u < WIDTH) & (v >= 0) & (v < HEIGHT)
        assert inside.mean() > 0.8  # a wide frame framed by its width may cut the top off
        covered = mask[v[inside].astype(int), u[inside].astype(int)]
        assert (covered > 0).mean() > 0.99, image["name"]


def test_what_colmap_files_we_write_we_read_back(exported: Path) -> None:
    text_folder, binary_folder = exported / "dataset" / "colmap", exported / "dataset" / "sparse/0"
    text = colmap_text_views(
        *((text_folder / f"{n}.txt").read_text() for n in ("cameras", "images"))
    )
    binary = colmap_binary_views(
        *((binary_folder / f"{n}.bin").read_bytes() for n in ("cameras", "images"))
    )
    for views in (text, binary):
        assert (views.width, views.height) == (WIDTH, HEIGHT) and len(views) == VIEWS
        for n in range(VIEWS):
            camera = read_frame_camera(exported / "frames" / f"frame.{n:04d}.exr")
            assert np.allclose(
                views.camera_to_world[n], camera.camera_to_world, atol=1e-6
            )  # EXR: float
            assert views.fov_x_deg[n] == pytest.approx(camera.fov_x_deg)


def test_every_view_renders_through_its_own_focal_length_and_principal_point(
    tmp_path: Path,
) -> None:
    """Each pixel's surface point, projected through its view's own pinhole, lands on that
    pixel's centre; the EXR says the lens, and a dataset of it gives it per frame."""
    poses = orbit_poses(
        np.array([[0.0, 0.2, 1.0], [1.0, 0.0, 0.0], [0.6, 0.6, 0.6]])
        / np.array([[1.02], [1.0], [1.04]]),
        np.zeros(3),
        4.0,
        0.0,
    )
    focal = np.array([60.0, 75.0, 52.0])
    principal = np.array([[40.0, 20.0], [32.0, 24.0], [25.5, 30.0]])
    usd = write_views(poses, focal, principal, (WIDTH, HEIGHT), resolve_scene("gnomon"),
                      tmp_path / "views.usda").path  # fmt: skip
    stage = Usd.Stage.Open(str(usd))
    renderer = FrameRenderer(
        stage, RenderOptions(width=WIDTH, height=HEIGHT, spp=1, aovs=("position",))
    )
    animation = read_animation(stage, [0, 1, 2])
    for n in range(3):
        renderer.move({p: m[n] for p, m in animation.transforms.items()}, n)
        surfaces = renderer.surfaces()
        rows, columns = np.nonzero(surfaces.hit)
        assert len(rows) > 30
        local = (
            np.c_[surfaces.position[rows, columns], np.ones(len(rows))] @ np.linalg.inv(poses[n]).T
        )[:, :3]
        u = principal[n, 0] + focal[n] * local[:, 0] / -local[:, 2]
        v = principal[n, 1] - focal[n] * local[:, 1] / -local[:, 2]
        assert np.abs(u - (columns + 0.5)).max() < 1e-3 and np.abs(v - (rows + 0.5)).max() < 1e-3
    render_animation(stage, tmp_path / "frames", RenderOptions(width=WIDTH, height=HEIGHT, spp=1))
    for n in range(3):
        camera = read_frame_camera(tmp_path / "frames" / f"frame.{n:04d}.exr")
        assert camera.principal == pytest.approx(tuple(principal[n]))
        assert WIDTH / 2 / np.tan(np.radians(camera.fov_x_deg) / 2) == pytest.approx(focal[n])
    export_dataset(
        tmp_path / "frames", usd, tmp_path / "dataset", points=10, formats=["nerfstudio"]
    )
    frames = json.loads((tmp_path / "dataset" / "transforms.json").read_text())["frames"]
    assert "fl_x" not in frames[0] and frames[1]["fl_x"] == pytest.approx(75.0)
    assert frames[2]["cx"] == pytest.approx(25.5) and frames[2]["cy"] == pytest.approx(30.0)


def test_no_silhouette_pixel_is_lighter_than_the_surface_beside_it(exported: Path) -> None:
    """The straight colour of a partly covered pixel, in the PNG, is no lighter than the
    lightest wholly covered pixel within two pixels of it (the rim is gone)."""
    edges = 0
    for n in range(VIEWS):
        image = rgba(exported / "dataset" / "images" / f"frame_{n:04d}.png")
        colour, alpha = image[..., :3], image[..., 3]
        opaque = alpha >= OPAQUE
        for y, x in zip(*np.nonzero((alpha > 0) & ~opaque), strict=True):
            window = (slice(max(y - 2, 0), y + 3), slice(max(x - 2, 0), x + 3))
            if opaque[window].any():
                edges += 1
                assert (
                    colour[y, x] <= colour[window][opaque[window]].max(axis=0) + 1.5 / 255
                ).all()
    assert edges > 50


def test_premultiplied_images_hold_the_colour_times_alpha(exported: Path, tmp_path: Path) -> None:
    export_dataset(exported / "frames", exported / "animation.usda", tmp_path, points=10,
                   formats=["nerfstudio"], alpha="premultiplied")  # fmt: skip
    image = rgba(tmp_path / "images" / "frame_0000.png")
    background = image[..., 3] == 0
    assert background.any() and (image[background][:, :3] == 0).all()
    frame = rgba(exported / "frames" / "frame.0000.exr")
    lit = image[..., 3] > 0.5
    assert np.corrcoef(image[lit][:, 0], frame[lit][:, 0])[0, 1] > 0.95


def test_3dgs_depth_params_give_back_the_depth(exported: Path) -> None:
    params = json.loads((exported / "dataset" / "sparse" / "0" / "depth_params.json").read_text())
    assert set(params) == {f"frame_{n:04d}" for n in range(VIEWS)}
    inverse = np.asarray(
        oiio.ImageBuf(str(exported / "dataset" / "inverse_depth" / "frame_0002.png")).get_pixels(
            oiio.UINT16
        )
    )[..., 0]
    depth = np.asarray(
        oiio.ImageBuf(str(exported / "dataset" / "depth" / "frame_0002.exr")).get_pixels(oiio.FLOAT)
    )[..., 0]
    seen = depth > 0
    entry = params["frame_0002"]
    recovered = inverse[seen] / 2**16 * entry["scale"] + entry["offset"]  # as 3DGS reads them
    assert np.allclose(recovered, 1 / depth[seen], rtol=2e-3)
    assert (inverse[~seen] == 0).all()
    transforms = json.loads((exported / "dataset" / "transforms.json").read_text())
    splits = [transforms[f"{s}_filenames"] for s in ("train", "val", "test")]
    assert sorted(itertools.chain(*splits)) == sorted(f["file_path"] for f in transforms["frames"])


PERFECT = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 4.0], [0.0, 0.0, 0.0, 1.0]]


def refusal(views: dict[str, object]) -> str:
    with pytest.raises(ValidationError) as caught:
        ViewsSpec.model_validate(views)
    first = caught.value.errors()[0]
    return f"{'.'.join(map(str, first['loc']))}: {first['msg']}"


def test_cameras_that_cannot_be_rendered_are_refused_naming_the_field() -> None:
    frame = {"transform_matrix": PERFECT}
    nerfstudio = {"w": 32, "h": 32, "fl_x": 30.0, "frames": [frame, frame]}
    assert ViewsSpec.model_validate({"nerfstudio": nerfstudio}).views.width == 32
    scaled = [[2.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 4.0], [0, 0, 0, 1.0]]
    assert "nerfstudio.frames.1.transform_matrix" in refusal(
        {"nerfstudio": {**nerfstudio, "frames": [frame, {"transform_matrix": scaled}]}}
    )
    assert "not rigid" in refusal(
        {"nerfstudio": {**nerfstudio, "frames": [{"transform_matrix": scaled}]}}
    )
    assert "nerfstudio.fl_x" in refusal({"nerfstudio": {**nerfstudio, "fl_x": 0}})
    assert "k1 = 0.1" in refusal({"nerfstudio": {**nerfstudio, "k1": 0.1}})
    assert "not a pinhole" in refusal(
        {"nerfstudio": {**nerfstudio, "camera_model": "OPENCV_FISHEYE"}}
    )
    assert "differ" in refusal({"nerfstudio": {**nerfstudio, "fl_y": 40.0}})
    assert "no w and h" in refusal({"nerfstudio": {"fl_x": 30.0, "frames": [frame]}})
    assert "exactly one" in refusal(
        {
            "nerfstudio": nerfstudio,
            "matrices": {
                "width": 1,
                "height": 1,
                "cameras": [{"camera_to_world": PERFECT, "fl_x": 1.0}],
            },
        }
    )
    assert "matrices.cameras.0.fl_x" in refusal(
        {
            "matrices": {
                "width": 8,
                "height": 8,
                "cameras": [{"camera_to_world": PERFECT, "fl_x": 0}],
            }
        }
    )
    assert "line 2: expected IMAGE_ID" in refusal(
        {"colmap": {"cameras": "1 PINHOLE 8 8 9 9 4 4\n", "images": "# c\n1 1 0 0\n"}}
    )
    assert "cameras: line 1: model OPENCV_FISHEYE" in refusal(
        {"colmap": {"cameras": "1 OPENCV_FISHEYE 8 8 9 9 4 4 0 0 0 0\n", "images": ""}}
    )
    assert "names camera 2" in refusal(
        {"colmap": {"cameras": "1 PINHOLE 8 8 9 9 4 4\n", "images": "1 1 0 0 0 0 0 0 2 a.png\n\n"}}
    )
    assert "norm" in refusal(
        {"colmap": {"cameras": "1 PINHOLE 8 8 9 9 4 4\n", "images": "1 2 0 0 0 0 0 0 1 a.png\n\n"}}
    )
    huge = base64.b64encode((2**40).to_bytes(8, "little")).decode()
    assert "more than its size holds" in refusal(
        {"colmap": {"cameras_bin": huge, "images_bin": huge}}
    )
    assert "cameras and images" in refusal({"colmap": {"cameras": "x"}})
