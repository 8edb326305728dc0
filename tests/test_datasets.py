"""Datasets checked the hard way: known points of the gnomon projected through each format's
camera land on them in its images; surface points land inside every view's mask."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Usd

from service.datasets import export_dataset, split_views
from service.motion.orbits import orbit_directions
from service.render import RenderOptions, render_animation
from service.rotation import matrix_from_quaternion
from service.usd import resolve_scene, write_orbit

from .helpers import cli

SIZE = 96
VIEWS = 50
#: The tips of the gnomon's arrows, by the channel of their colour (X red, Y green, Z blue).
TIPS = {0: (0.9, 0.0, 0.0), 1: (0.0, 0.9, 0.0), 2: (0.0, 0.0, 0.9)}
GL_TO_CV = np.diag([1.0, -1.0, -1.0])


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("dataset")
    directions = orbit_directions("fibonacci", VIEWS)
    usd = write_orbit(directions, resolve_scene("gnomon"), folder / "orbit.usda").path
    options = RenderOptions(width=SIZE, height=SIZE, spp=16, max_depth=3)
    render_animation(Usd.Stage.Open(str(usd)), folder / "frames", options)
    export_dataset(folder / "frames", usd, folder / "out", points=2000, seed=5)
    return folder / "out"


def image(path: Path) -> np.ndarray:
    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.UINT8))


def found(rgba: np.ndarray, uv: tuple[float, float], channel: int) -> bool:
    """Whether the colour of ``channel``'s arrow is within 2 pixels of ``uv``."""
    u, v = int(uv[0]), int(uv[1])
    window = rgba[max(v - 2, 0) : v + 3, max(u - 2, 0) : u + 3, :3].astype(int)
    others = [c for c in range(3) if c != channel]
    return bool((window[..., channel] > window[..., others].max(axis=-1) + 30).any())


def opencv_pixel(point: Any, rotation: np.ndarray, translation: np.ndarray, k: tuple) -> tuple:
    x, y, z = rotation @ np.asarray(point) + translation
    fx, fy, cx, cy = k
    return fx * x / z + cx, fy * y / z + cy


def nerfstudio_views(folder: Path) -> list[tuple[str, Any]]:
    document = json.loads((folder / "transforms.json").read_text())
    assert document["camera_model"] == "OPENCV" and document["w"] == document["h"] == SIZE
    k = (document["fl_x"], document["fl_y"], document["cx"], document["cy"])
    views = []
    for frame in document["frames"]:
        world_to_camera = np.linalg.inv(np.array(frame["transform_matrix"]))
        rotation = GL_TO_CV @ world_to_camera[:3, :3]
        translation = GL_TO_CV @ world_to_camera[:3, 3]
        views.append(
            (frame["file_path"], lambda p, r=rotation, t=translation: opencv_pixel(p, r, t, k))
        )
    return views


def nerf_synthetic_views(folder: Path) -> list[tuple[str, Any]]:
    views = []
    for split in ("train", "val", "test"):
        document = json.loads((folder / f"transforms_{split}.json").read_text())
        focal = 0.5 * SIZE / math.tan(document["camera_angle_x"] / 2)
        for frame in document["frames"]:
            world_to_camera = np.linalg.inv(np.array(frame["transform_matrix"]))

            def pixel(p: Any, m: np.ndarray = world_to_camera, f: float = focal) -> tuple:
                x, y, z, _ = m @ np.array([*p, 1.0])
                return SIZE / 2 + f * x / -z, SIZE / 2 - f * y / -z

            views.append((frame["file_path"].removeprefix("./") + ".png", pixel))
    return views


def colmap_views(folder: Path) -> list[tuple[str, Any]]:
    camera = (folder / "colmap" / "cameras.txt").read_text().splitlines()[1].split()
    assert camera[1] == "PINHOLE"
    k = tuple(float(v) for v in camera[4:8])
    lines = (folder / "colmap" / "images.txt").read_text().splitlines()[1:]
    views = []
    for line in lines[::2]:  # each image, then its empty points line
        fields = line.split()
        q, t = np.array(fields[1:5], dtype=float), np.array(fields[5:8], dtype=float)
        rotation = matrix_from_quaternion(q)
        views.append((f"images/{fields[9]}", lambda p, r=rotation, tt=t: opencv_pixel(p, r, tt, k)))
    return views


@pytest.mark.parametrize("views", [nerfstudio_views, nerf_synthetic_views, colmap_views])
def test_every_formats_cameras_see_the_arrow_tips_where_the_images_show_them(
    dataset: Path, views: Any
) -> None:
    listed = views(dataset)
    assert len(listed) == VIEWS
    for name, project in listed:
        rgba = image(dataset / name)
        hits = [found(rgba, project(tip), channel) for channel, tip in TIPS.items()]
        assert sum(hits) >= 2, name  # one tip may hide behind the sphere or another arrow


def test_surface_points_land_inside_every_views_mask(dataset: Path) -> None:
    lines = (dataset / "points3D.ply").read_text().splitlines()
    start = lines.index("end_header") + 1
    points = np.array([[float(v) for v in line.split()[:3]] for line in lines[start:]])
    assert len(points) == 2000
    for name, project in nerfstudio_views(dataset):
        mask = image(dataset / name.replace("images/", "masks/"))[..., 0]
        assert np.array_equal(mask, image(dataset / name)[..., 3])  # the mask is the alpha
        inside = [mask[int(v), int(u)] > 0 for u, v in map(project, points)]
        assert np.mean(inside) > 0.97, name


def test_splits_are_disjoint_whole_and_come_again_from_their_seed() -> None:
    splits = split_views(50, (0.8, 0.1, 0.1), seed=3)
    assert [len(v) for v in splits.values()] == [40, 5, 5]
    assert sorted(i for views in splits.values() for i in views) == list(range(50))
    assert split_views(50, (0.8, 0.1, 0.1), seed=3) == splits
    assert split_views(50, (0.8, 0.1, 0.1), seed=4) != splits


def test_the_cli_exports_and_refuses_a_bad_format(dataset: Path, tmp_path: Path) -> None:
    frames = dataset.parent / "frames"
    usd = dataset.parent / "orbit.usda"
    made = cli(
        "dataset", str(frames), "--usd", str(usd), "-o", str(tmp_path / "d"), "--points", "10"
    )
    assert made.returncode == 0, made.stderr
    assert (tmp_path / "d" / "transforms_train.json").is_file()
    refused = cli("dataset", str(frames), "--usd", str(usd), "--format", "ply", "-o", str(tmp_path))
    assert refused.returncode == 2 and "unknown dataset format 'ply'" in refused.stderr
    turning = tmp_path / "turntable"
    made = cli("turntable", "--scene", "die", "--frames", "2", "--width", "8", "--height", "8",
               "--spp", "1", "-o", str(turning))  # fmt: skip
    assert made.returncode == 0, made.stderr
    refused = cli("dataset", str(turning / "frames"), "-o", str(tmp_path / "t"))
    assert refused.returncode == 2 and "the model turns in these frames" in refused.stderr
