"""Orbits: viewpoints on the sphere, the camera moving around a still model, frames that
see the model where each camera says."""

from __future__ import annotations

import math
from pathlib import Path

import drjit as dr
import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Usd

from service.motion.orbits import PATTERNS, look_at, orbit_directions, orbit_poses
from service.render import FrameRenderer, RenderOptions, render_animation
from service.usd import resolve_scene, write_orbit

from .helpers import cli

#: The tips of the gnomon's arrows (length 0.9 along each axis), and their colours' channel.
TIPS = {0: (0.9, 0.0, 0.0), 1: (0.0, 0.9, 0.0), 2: (0.0, 0.0, 0.9)}


def elevations(directions: np.ndarray) -> np.ndarray:
    return np.degrees(np.arcsin(np.clip(directions[:, 1], -1, 1)))


@pytest.mark.parametrize("pattern", PATTERNS)
def test_every_pattern_gives_unit_directions_in_its_band(pattern: str) -> None:
    directions = orbit_directions(pattern, 50, seed=3, elevation_deg=(-30.0, 60.0))  # type: ignore[arg-type]
    assert directions.shape == (50, 3)
    assert np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    lowest = 0.0 if pattern in ("hemisphere", "spiral") else -30.0
    assert np.all(elevations(directions) >= lowest - 1e-9)
    assert np.all(elevations(directions) <= 60.0 + 1e-9)


def test_the_fibonacci_lattice_covers_the_sphere_evenly() -> None:
    directions = orbit_directions("fibonacci", 200)
    angles = np.degrees(np.arccos(np.clip(directions @ directions.T, -1, 1)))
    np.fill_diagonal(angles, 180.0)
    nearest = angles.min(axis=1)
    # Even coverage: every view's nearest neighbour at about the same distance, and no
    # point of the sphere far from a view (checked on random points).
    assert nearest.max() / nearest.min() < 1.6
    probe = np.random.default_rng(0).normal(size=(2000, 3))
    probe /= np.linalg.norm(probe, axis=1, keepdims=True)
    farthest = np.degrees(np.arccos(np.clip(probe @ directions.T, -1, 1)).min(axis=1)).max()
    assert farthest < 1.2 * nearest.max()
    assert abs(float(np.mean(directions[:, 1]))) < 1e-9  # as many views below as above


def test_random_views_come_again_from_their_seed_and_rings_keep_their_elevation() -> None:
    first, again = (orbit_directions("random", 20, seed=7) for _ in range(2))
    assert np.array_equal(first, again)
    assert not np.array_equal(first, orbit_directions("random", 20, seed=8))
    ring = orbit_directions("ring", 12, elevation_deg=(20.0, 20.0))
    assert np.allclose(elevations(ring), 20.0)
    with pytest.raises(ValueError, match="unknown orbit pattern 'cube'"):
        orbit_directions("cube", 4)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="elevation_deg"):
        orbit_directions("fibonacci", 4, elevation_deg=(50.0, 10.0))


@pytest.mark.parametrize("roll", [0.0, 30.0])
def test_a_pose_looks_at_the_centre_with_orthonormal_axes(roll: float) -> None:
    directions = np.vstack([orbit_directions("fibonacci", 20), [[0, 1, 0], [0, -1, 0]]])
    centre = np.array([0.2, -0.1, 0.3])
    for pose in orbit_poses(directions, centre, 3.0, roll):
        rotation = pose[:3, :3]
        assert np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
        assert np.linalg.det(rotation) == pytest.approx(1.0)
        forward = -rotation[:, 2]  # the camera looks down −Z
        assert np.allclose(pose[:3, 3] + 3.0 * forward, centre)
    level = look_at([0, 0, 5], [0, 0, 0], roll)
    assert math.degrees(math.atan2(-level[0, 1], level[1, 1])) == pytest.approx(roll)


def test_the_cli_orbits_a_scene_and_refuses_a_bad_band(tmp_path: Path) -> None:
    made = cli(
        "orbit", "--scene", "die", "--pattern", "hemisphere", "--views", "3",
        "--width", "16", "--height", "16", "--preset", "draft", "-o", str(tmp_path),
    )  # fmt: skip
    assert made.returncode == 0, made.stderr
    assert len(list((tmp_path / "frames").glob("frame.*.exr"))) == 3
    stage = Usd.Stage.Open(str(tmp_path / "animation.usda"))
    orbit = stage.GetRootLayer().customLayerData["arcball"]["orbit"]
    assert orbit["pattern"] == "hemisphere" and orbit["views"] == 3 and not orbit["ground"]
    assert not stage.GetPrimAtPath("/World/Environment/Ground").IsActive()  # left out
    refused = cli("orbit", "--elevation", "50,10", "-o", str(tmp_path / "bad"))
    assert refused.returncode == 2 and "use −90 ≤ lowest ≤ highest ≤ 90" in refused.stderr


def project(point: tuple[float, ...], world_to_camera: np.ndarray, fov_x: float, size: int):
    camera = world_to_camera @ np.array([*point, 1.0])
    scale = 1.0 / math.tan(math.radians(fov_x) / 2)
    x, y = camera[0] / -camera[2] * scale, camera[1] / -camera[2] * scale
    return (x + 1) / 2 * size, (1 - y) / 2 * size


def test_an_orbit_moves_the_camera_and_each_frame_sees_the_model_where_its_camera_says(
    tmp_path: Path,
) -> None:
    directions = orbit_directions("fibonacci", 8, elevation_deg=(-60.0, 60.0))
    written = write_orbit(directions, resolve_scene("gnomon"), tmp_path / "orbit.usda")
    stage = Usd.Stage.Open(str(written.path))
    assert "one camera time sample per view" in str(
        stage.GetRootLayer().customLayerData["arcball"]["interpolation"]
    )
    size = 128
    options = RenderOptions(
        width=size, height=size, spp=16, max_depth=3, png=True, aovs=("depth", "normal")
    )  # the surface pass too: with the camera moving, it must not compile again either
    renderer = FrameRenderer(stage, options)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()
    result = render_animation(stage, tmp_path / "frames", options, renderer=renderer)
    compiled = [k for k in dr.kernel_history() if k.get("type") == dr.KernelType.JIT]
    per_frame = len(compiled) // len(result.frames)
    assert per_frame and all(k["cache_hit"] for k in compiled[per_frame:])  # after frame 0
    found = 0
    for frame in result.frames:
        spec = oiio.ImageInput.open(str(frame.path)).spec()
        world_to_camera = np.array(spec.getattribute("worldToCamera")).reshape(4, 4).T
        fov = spec.get_float_attribute("arcball:fov_x_deg")
        png = oiio.ImageBuf(str(frame.path.with_suffix(".png"))).get_pixels(oiio.UINT8)
        camera_to_world = np.linalg.inv(world_to_camera)
        assert np.allclose(
            -camera_to_world[:3, 2], -directions[frame.index], atol=1e-9
        )  # it looks back along its direction, at the centre
        for channel, tip in TIPS.items():
            u, v = project(tip, world_to_camera, fov, size)
            window = png[max(int(v) - 2, 0) : int(v) + 3, max(int(u) - 2, 0) : int(u) + 3].astype(
                int
            )
            others = [c for c in range(3) if c != channel]
            dominant = window[..., channel] > window[..., others].max(axis=-1) + 30
            found += bool(dominant.any())
    assert found >= 0.9 * 3 * len(result.frames)  # a tip may hide behind the sphere
