"""A user's USD names the prim to turn and frame (``FILE#/PRIM``): orbits and datasets frame
that prim, not the whole stage, and the rest of the file stays still around it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Usd, UsdGeom, UsdLux

from service.motion import turntable_animation
from service.motion.orbits import orbit_directions
from service.render import RenderOptions, render_animation
from service.usd import SceneError, read_animation, resolve_scene, write_animation, write_orbit

from .helpers import cli


@pytest.fixture
def yard(tmp_path: Path) -> Path:
    """A 1 m ball on a 100 m yard, with a light, in one file (the default prim holds both)."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "yard.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    world = UsdGeom.Xform.Define(stage, "/Yard")
    stage.SetDefaultPrim(world.GetPrim())
    ball = UsdGeom.Sphere.Define(stage, "/Yard/Ball")
    ball.CreateRadiusAttr(0.5)
    ball.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.5, 0.0))
    ground = UsdGeom.Cube.Define(stage, "/Yard/Ground")
    ground.AddTranslateOp().Set(Gf.Vec3d(0.0, -0.05, 0.0))
    ground.AddScaleOp().Set(Gf.Vec3f(50.0, 0.05, 50.0))
    UsdLux.DistantLight.Define(stage, "/Yard/Sun").CreateIntensityAttr(3.0)
    stage.GetRootLayer().Save()
    return tmp_path / "yard.usda"


def orbit_distance(path: Path) -> float:
    stage = Usd.Stage.Open(str(path))
    pose = read_animation(stage, [0]).transforms["/World/OrbitCamera"][0]
    return float(np.linalg.norm(pose[:3, 3] - np.array([0.0, 0.5, 0.0])))


def test_an_orbit_frames_the_named_prim_not_the_whole_stage(yard: Path, tmp_path: Path) -> None:
    directions = orbit_directions("ring", 2, elevation_deg=(20.0, 20.0))
    whole = write_orbit(directions, resolve_scene(str(yard)), tmp_path / "whole" / "a.usda").path
    ball = write_orbit(
        directions, resolve_scene(f"{yard}#/Yard/Ball"), tmp_path / "ball" / "a.usda"
    ).path
    assert orbit_distance(whole) > 100  # the yard's diagonal
    assert 1.5 < orbit_distance(ball) < 4.0  # the ball's box fills the view
    stage = Usd.Stage.Open(str(ball))
    assert not stage.GetPrimAtPath("/World/Environment/Rest/Ground").IsActive()  # orbits: no ground
    assert stage.GetPrimAtPath("/World/Environment/Rest/Sun").IsActive()  # its light stays
    kept = write_orbit(directions, resolve_scene(f"{yard}#/Yard/Ball"), tmp_path / "kept" / "a.usda",
                       ground=True).path  # fmt: skip
    assert Usd.Stage.Open(str(kept)).GetPrimAtPath("/World/Environment/Rest/Ground").IsActive()


def test_only_the_named_prim_turns_and_the_rest_stays_still(yard: Path, tmp_path: Path) -> None:
    animation = turntable_animation(frames=2, axis=(0.0, 0.0, 1.0), degrees=90.0, fps=24.0)
    usd = write_animation(animation, resolve_scene(f"{yard}#/Yard/Ball"), tmp_path / "t.usda").path
    options = RenderOptions(width=32, height=32, spp=1, max_depth=2, aovs=("instance", "object"))
    render_animation(Usd.Stage.Open(str(usd)), tmp_path / "frames", options)
    named = json.loads(
        oiio.ImageInput.open(str(tmp_path / "frames" / "frame.0000.exr"))
        .spec()
        .get_string_attribute("arcball:instances")
    )
    assert sorted(named.values()) == ["/World/Environment/Rest/Ground", "/World/Object/Model"]
    frames = [np.asarray(oiio.ImageBuf(str(tmp_path / "frames" / f"frame.{n:04d}.exr")).get_pixels(oiio.FLOAT))
              for n in range(2)]  # fmt: skip
    ground = next(int(k) for k, v in named.items() if v.endswith("Ground"))
    ids = [np.rint(f[..., 4]).astype(int) for f in frames]
    assert (ids[0] == ground).sum() > 20 and (
        (ids[0] == ground) == (ids[1] == ground)
    ).mean() > 0.95


def test_a_prim_the_file_lacks_is_refused(yard: Path, tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="no prim '/Yard/Teapot' in it"):
        resolve_scene(f"{yard}#/Yard/Teapot")
    refused = cli(
        "orbit", "--scene", f"{yard}#/Yard/Teapot", "--usd-only", "-o", str(tmp_path / "o")
    )
    assert refused.returncode == 2 and "no prim '/Yard/Teapot'" in refused.stderr
