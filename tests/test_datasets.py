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
from service.motion import turntable_animation
from service.motion.orbits import orbit_directions
from service.render import FrameRenderer, RenderOptions, render_animation
from service.rotation import matrix_from_quaternion
from service.usd import read_animation, resolve_scene, write_animation, write_orbit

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


def image(path: Path, kind: Any = oiio.UINT8) -> np.ndarray:
    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(kind))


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


def test_a_turntable_moved_onto_the_camera_exports_views_that_see_the_arrow_tips(
    tmp_path: Path,
) -> None:
    animation = turntable_animation(frames=6, axis=(1.0, 1.0, 0.0), degrees=300)
    scene = resolve_scene("gnomon")
    usd = write_animation(animation, scene, tmp_path / "turn.usda", camera_motion=True).path
    still = write_animation(animation, scene, tmp_path / "still" / "turn.usda").path
    options = RenderOptions(width=SIZE, height=SIZE, spp=16, max_depth=3)
    render_animation(Usd.Stage.Open(str(usd)), tmp_path / "frames", options)
    export_dataset(tmp_path / "frames", usd, tmp_path / "out", formats=["nerfstudio"], points=10)
    listed = nerfstudio_views(tmp_path / "out")
    assert len(listed) == 6
    for name, project in listed:
        rgba = image(tmp_path / "out" / name)
        assert sum(found(rgba, project(tip), channel) for channel, tip in TIPS.items()) >= 2
    # Each view's camera is the turning stage's camera carried back by the object's turn.
    turning = read_animation(Usd.Stage.Open(str(still)))
    poses = [np.array(f["transform_matrix"]) for f in
             json.loads((tmp_path / "out" / "transforms.json").read_text())["frames"]]  # fmt: skip
    camera = FrameRenderer(Usd.Stage.Open(str(still)), options).translation.camera.to_world
    for frame, pose in enumerate(poses):
        turn = turning.transforms["/World/Object"][frame]
        assert np.allclose(pose, np.linalg.inv(turn) @ camera, atol=1e-5)


GLOBE_RADIUS = 0.6  # the globe is a sphere about the origin (its facets within 0.4 mm)


@pytest.fixture(scope="module")
def globe_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("globe")
    directions = orbit_directions("fibonacci", 8)
    usd = write_orbit(directions, resolve_scene("globe"), folder / "orbit.usda").path
    options = RenderOptions(width=64, height=48, spp=4, max_depth=2, aovs=("depth", "normal"))
    render_animation(Usd.Stage.Open(str(usd)), folder / "frames", options)
    export_dataset(folder / "frames", usd, folder / "out", formats=["nerfstudio"], points=10)
    return folder / "out"


def test_depth_lifts_every_seen_pixel_onto_the_model_and_normals_face_out(
    globe_dataset: Path,
) -> None:
    document = json.loads((globe_dataset / "transforms.json").read_text())
    unit = document["depth_unit_scale_factor"]
    fx, fy, cx, cy = (document[k] for k in ("fl_x", "fl_y", "cx", "cy"))
    rows, columns = np.mgrid[0 : document["h"], 0 : document["w"]]
    for frame in document["frames"]:
        depth = image(globe_dataset / frame["depth_file_path"], oiio.UINT16)[..., 0] * unit
        exact = np.asarray(
            oiio.ImageBuf(
                str(globe_dataset / frame["depth_file_path"].replace(".png", ".exr"))
            ).get_pixels(oiio.FLOAT)
        )[..., 0]
        assert np.allclose(depth, exact, atol=0.5 * unit)  # the PNG is the EXR in millimetres
        mask = image(globe_dataset / frame["mask_path"])[..., 0]
        seen = depth > 0
        assert not seen[mask == 0].any() and seen[mask == 255].all()
        camera_to_world = np.array(frame["transform_matrix"])
        eye = camera_to_world[:3, 3]
        # The view axis passes through the globe's centre: depth there is the distance to it.
        centre = exact[document["h"] // 2, document["w"] // 2]
        assert abs(centre - (np.linalg.norm(eye) - GLOBE_RADIUS)) < 0.01 * centre
        z = exact[seen]
        in_camera = np.stack(
            [(columns[seen] + 0.5 - cx) / fx * z, -(rows[seen] + 0.5 - cy) / fy * z, -z]
        )
        lifted = (camera_to_world[:3, :3] @ in_camera).T + eye
        assert np.allclose(np.linalg.norm(lifted, axis=1), GLOBE_RADIUS, atol=1e-3), frame
        encoded = image(globe_dataset / frame["normal_file_path"]).astype(float)
        assert not encoded[~seen].any()
        normal = (encoded[seen] / 127.5 - 1.0) @ camera_to_world[:3, :3].T  # camera → world
        cosine = np.sum(unit_rows(normal) * unit_rows(lifted), axis=1)
        assert np.all(cosine > math.cos(math.radians(3.0))), frame


def unit_rows(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)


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
    frames_listed = json.loads((tmp_path / "d" / "transforms.json").read_text())["frames"]
    assert "depth_file_path" not in frames_listed[0]  # the frames have no Z channel
    refused = cli("dataset", str(frames), "--usd", str(usd), "--depth", "-o", str(tmp_path / "z"))
    assert refused.returncode == 2 and "no Z channel" in refused.stderr
    assert "--aov depth" in refused.stderr
    refused = cli("dataset", str(frames), "--usd", str(usd), "--format", "ply", "-o", str(tmp_path))
    assert refused.returncode == 2 and "unknown dataset format 'ply'" in refused.stderr
    turning = tmp_path / "turntable"
    made = cli("turntable", "--scene", "die", "--frames", "2", "--width", "8", "--height", "8",
               "--spp", "1", "-o", str(turning))  # fmt: skip
    assert made.returncode == 0, made.stderr
    refused = cli("dataset", str(turning / "frames"), "-o", str(tmp_path / "t"))
    assert refused.returncode == 2 and "the model turns in these frames" in refused.stderr
    made = cli("turntable", "--scene", "die", "--frames", "2", "--width", "8", "--height", "8",
               "--spp", "1", "--aov", "depth", "--camera-motion", "-o", str(turning))  # fmt: skip
    assert made.returncode == 0, made.stderr
    made = cli("dataset", str(turning / "frames"), "-o", str(tmp_path / "t"), "--no-normals")
    assert made.returncode == 0, made.stderr
    assert (tmp_path / "t" / "depth" / "frame_0001.png").is_file()
    assert not (tmp_path / "t" / "normals").exists()
