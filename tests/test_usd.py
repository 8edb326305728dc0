"""USD animations written, read back, validated, moved; user models; bad input."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

from service.motion import (
    animation_from_drag,
    parse_drag_path,
    split_wide_steps,
    turntable_animation,
)
from service.rotation import (
    angle_between,
    axis_angle_from_quaternion,
    quaternion_from_axis_angle,
    quaternion_from_matrix,
    sample_keyframes,
)
from service.usd import (
    ROTATION_OPS,
    SceneError,
    UsdWriteError,
    read_animation,
    resolve_scene,
    shipped_scenes,
    validation_errors,
    write_animation,
)

from .helpers import ROOT, cli

EXAMPLES = sorted((ROOT / "examples").glob("*.json"))


def open_stage(path: Path) -> Usd.Stage:
    return Usd.Stage.Open(str(path))


def object_orientations(stage: Usd.Stage) -> np.ndarray:
    """World orientation of /World/Object at every frame, through our reader."""
    matrices = read_animation(stage).transforms["/World/Object"]
    return quaternion_from_matrix(matrices[:, :3, :3])


def attribute_orientations(stage: Usd.Stage) -> np.ndarray:
    """The orient op's own value at every frame: what USD interpolates."""
    op = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Object")).GetOrderedXformOps()[0]
    frames = np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 1)
    values = [op.Get(float(code)) for code in frames]
    return np.array([[q.GetReal(), *q.GetImaginary()] for q in values])


def test_every_shipped_scene_is_valid_and_complete() -> None:
    scenes = shipped_scenes()
    assert set(scenes) == {"gnomon", "die", "knot", "globe", "boulder"}
    for scene in scenes.values():
        stage = scene.stage
        assert validation_errors(stage) == []
        assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
        assert stage.GetPrimAtPath("/Scene/Model") and stage.GetPrimAtPath(
            "/Scene/Environment/Ground"
        )
        assert len(scene.cameras()) == 1 and len(scene.lights()) >= 2
        assert all(
            str(p.GetPath()).startswith("/Scene/Environment")
            for p in scene.cameras() + scene.lights()
        )
        assert scene.triangle_count() > 0 and scene.description
        low, high = scene.bounds()
        assert np.all(high - low > 0.1) and np.all(np.abs(low) < 1.5) and np.all(np.abs(high) < 1.5)


def signed_volume(mesh: UsdGeom.Mesh) -> float:
    points = np.array(mesh.GetPointsAttr().Get())
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get())
    volume, offset = 0.0, 0
    for count in counts:
        face = points[indices[offset : offset + count]]
        offset += count
        volume += (
            sum(np.dot(face[0], np.cross(face[j], face[j + 1])) for j in range(1, count - 1)) / 6
        )
    return volume


@pytest.mark.parametrize("name", ["gnomon", "die", "knot", "globe", "boulder"])
def test_closed_model_meshes_wind_outward(name: str) -> None:
    stage = shipped_scenes()[name].stage
    closed = [
        p
        for p in Usd.PrimRange(stage.GetPrimAtPath("/Scene/Model"))
        if p.IsA(UsdGeom.Mesh) and p.GetName() != "Pips"
    ]
    assert closed
    for prim in closed:
        assert signed_volume(UsdGeom.Mesh(prim)) > 0, prim.GetPath()


def test_globe_texture_resolves() -> None:
    stage = shipped_scenes()["globe"].stage
    texture = (
        stage.GetPrimAtPath("/Scene/Model/Looks/Earth/Texture").GetAttribute("inputs:file").Get()
    )
    assert Path(texture.resolvedPath).is_file() and texture.path == "./globe.png"


def test_scene_generator_reproduces_the_committed_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from scenes import make_scenes

    monkeypatch.setattr(make_scenes, "HERE", tmp_path)
    make_scenes.main()
    for name in ("gnomon", "die", "knot", "globe"):
        assert (tmp_path / name / f"{name}.usda").read_text() == (
            ROOT / "scenes" / name / f"{name}.usda"
        ).read_text()
    assert (tmp_path / "globe" / "globe.png").read_bytes() == (
        ROOT / "scenes" / "globe" / "globe.png"
    ).read_bytes()


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.stem)
@pytest.mark.parametrize("suffix", [".usda", ".usdc"])
def test_stage_at_every_frame_equals_the_cli_frames(
    tmp_path: Path, example: Path, suffix: str
) -> None:
    keys = cli("keyframes", str(example), "-o", str(tmp_path / "keys.json"))
    assert keys.returncode == 0, keys.stderr
    frames = np.array(
        [f["orientation"] for f in json.loads((tmp_path / "keys.json").read_text())["frames"]]
    )
    usd = tmp_path / f"animation{suffix}"
    made = cli("animate", str(example), "--scene", "gnomon", "-o", str(usd))
    assert made.returncode == 0, made.stderr
    assert "0 validation errors" in made.stdout
    stage = open_stage(usd)
    assert validation_errors(stage) == []
    assert stage.GetEndTimeCode() == len(frames) - 1 and stage.GetStartTimeCode() == 0
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == 24
    assert np.all(angle_between(attribute_orientations(stage), frames) < 1e-5)
    assert np.all(angle_between(object_orientations(stage), frames) < 1e-5)
    # The model's meshes turn with the object.
    mesh = read_animation(stage).transforms["/World/Object/Model/ArrowX"]
    assert np.all(angle_between(quaternion_from_matrix(mesh[:, :3, :3]), frames) < 1e-5)


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.stem)
def test_reduced_keys_reproduce_every_frame_within_tolerance(tmp_path: Path, example: Path) -> None:
    animation = animation_from_drag(parse_drag_path(example.read_text()))
    written = write_animation(animation, resolve_scene("die"), tmp_path / "a.usda")
    stage = open_stage(written.path)
    samples = animation.samples
    assert samples is not None
    from_every_sample = sample_keyframes(samples.times, samples.orientations, animation.frame_times)
    error = np.degrees(angle_between(object_orientations(stage), from_every_sample))
    assert error.max() <= 0.05 + 1e-4
    key_codes = (
        UsdGeom.Xformable(stage.GetPrimAtPath("/World/Object"))
        .GetOrderedXformOps()[0]
        .GetTimeSamples()
    )
    assert len(key_codes) == written.time_samples < len(samples.times)


@pytest.mark.parametrize("rotation_op", ROTATION_OPS)
def test_rotation_ops(tmp_path: Path, rotation_op: str) -> None:
    animation = animation_from_drag(parse_drag_path(EXAMPLES[0].read_text()))
    written = write_animation(
        animation, resolve_scene("gnomon"), tmp_path / "a.usda", rotation_op=rotation_op
    )
    stage = open_stage(written.path)
    assert validation_errors(stage) == []
    ops = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Object")).GetOrderedXformOps()
    assert len(ops) == 1
    expected = "xformOp:orient" if rotation_op == "orient" else f"xformOp:rotate{rotation_op[-3:]}"
    assert ops[0].GetOpName() == expected
    assert np.all(angle_between(object_orientations(stage), animation.frame_orientations) < 1e-5)
    if rotation_op != "orient":
        values = np.array([ops[0].Get(float(c)) for c in range(len(animation.frame_times))])
        # Unwrapped: no whole-turn jumps (near gimbal lock the outer angles may still swing fast).
        assert np.max(np.abs(np.diff(values, axis=0))) < 180.0
        assert written.time_samples == len(animation.frame_times)


def test_euler_op_warns_near_gimbal_lock(tmp_path: Path) -> None:
    tilt = turntable_animation(frames=24, axis=(0, 1, 0), degrees=180)  # passes yaw ±90°
    written = write_animation(
        tilt, resolve_scene("gnomon"), tmp_path / "a.usda", rotation_op="euler-YXZ"
    )
    assert not written.warnings  # YXZ's middle axis is X: no lock turning about Y
    written = write_animation(
        tilt, resolve_scene("gnomon"), tmp_path / "b.usda", rotation_op="euler-XYZ"
    )
    assert any("gimbal lock" in w for w in written.warnings)


def test_spline_writes_one_sample_per_frame(tmp_path: Path) -> None:
    animation = animation_from_drag(
        parse_drag_path(EXAMPLES[0].read_text()), interpolation="spline"
    )
    written = write_animation(animation, resolve_scene("gnomon"), tmp_path / "a.usda")
    assert written.time_samples == len(animation.frame_times)
    assert np.all(
        angle_between(object_orientations(open_stage(written.path)), animation.frame_orientations)
        < 1e-5
    )


def test_full_turntable_never_takes_the_short_way_back(tmp_path: Path) -> None:
    made = cli("turntable", "--scene", "die", "--frames", "48", "--usd-only", "-o", str(tmp_path))
    assert made.returncode == 0, made.stderr
    stage = open_stage(tmp_path / "animation.usda")
    assert validation_errors(stage) == []
    fine = np.linspace(0, 47, 47 * 8 + 1)
    q = quaternion_from_matrix(read_animation(stage, fine).transforms["/World/Object"][:, :3, :3])
    # Unwrapped signed angle about +y must rise steadily by 7.5° per frame.
    signed = np.unwrap(2 * np.arctan2(q[:, 2], q[:, 0]))
    assert np.allclose(np.diff(signed), np.radians(7.5 / 8), atol=1e-5)
    key_codes = (
        UsdGeom.Xformable(stage.GetPrimAtPath("/World/Object"))
        .GetOrderedXformOps()[0]
        .GetTimeSamples()
    )
    assert len(key_codes) >= 4


def test_keys_for_usd_splits_wide_steps() -> None:
    q = quaternion_from_axis_angle([0, 1, 0], np.radians([0.0, 170.0]))
    times, keys = split_wide_steps(np.array([0.0, 1.0]), q)
    assert len(times) == 3 and np.allclose(np.degrees(axis_angle_from_quaternion(keys[1])[1]), 85.0)


def test_provenance_in_custom_layer_data(tmp_path: Path) -> None:
    made = cli("animate", str(EXAMPLES[0]), "-o", str(tmp_path / "a.usda"))
    assert made.returncode == 0, made.stderr
    data = Sdf.Layer.OpenAsAnonymous(str(tmp_path / "a.usda")).customLayerData["arcball"]
    import hashlib

    assert data["drag_sha256"] == hashlib.sha256(EXAMPLES[0].read_bytes()).hexdigest()
    assert data["mode"] == "shoemake" and data["tolerance_deg"] == pytest.approx(0.05)
    assert data["keyframes"] > 1 and 0 < data["max_error_deg"] <= 0.05 and data["version"]


def test_references_resolve_after_the_folder_moves(tmp_path: Path) -> None:
    animation = turntable_animation(frames=12)
    written = write_animation(
        animation, resolve_scene("globe"), tmp_path / "out" / "animation.usdc"
    )
    moved = shutil.move(tmp_path / "out", tmp_path / "elsewhere" / "renamed")
    stage = open_stage(Path(moved) / "animation.usdc")
    assert not stage.GetCompositionErrors()
    assert validation_errors(stage) == []
    assert stage.GetPrimAtPath("/World/Object/Model/Earth").IsA(UsdGeom.Mesh)
    assert stage.GetPrimAtPath("/World/Environment/Camera").IsA(UsdGeom.Camera)
    texture = (
        stage.GetPrimAtPath("/World/Object/Model/Looks/Earth/Texture")
        .GetAttribute("inputs:file")
        .Get()
    )
    assert Path(texture.resolvedPath).is_file() and str(moved) in texture.resolvedPath
    assert not written.path.exists()


def user_model(path: Path, with_camera_and_light: bool = False) -> Path:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Thing")
    stage.SetDefaultPrim(root.GetPrim())
    cube = UsdGeom.Cube.Define(stage, "/Thing/Box")  # a cube off the pivot: 0.5…2.5 in x
    cube.CreateSizeAttr(2.0)
    cube.AddTranslateOp().Set(Gf.Vec3d(1.5, 0.2, 0.0))
    cube.CreateExtentAttr([(-1, -1, -1), (1, 1, 1)])
    if with_camera_and_light:
        camera = UsdGeom.Camera.Define(stage, "/Thing/Cam")
        camera.AddTranslateOp().Set(Gf.Vec3d(0, 0, 12))
        UsdLux.SphereLight.Define(stage, "/Thing/Lamp").AddTranslateOp().Set(Gf.Vec3d(3, 3, 3))
    stage.GetRootLayer().Save()
    return path


def test_user_model_without_camera_gets_one_that_sees_it(tmp_path: Path) -> None:
    (tmp_path / "model").mkdir()
    model = user_model(tmp_path / "model" / "thing.usda")
    animation = animation_from_drag(parse_drag_path(EXAMPLES[1].read_text()))
    written = write_animation(animation, resolve_scene(model), tmp_path / "out" / "a.usda")
    assert any("camera" in w for w in written.warnings) and any(
        "lights" in w for w in written.warnings
    )
    stage = open_stage(written.path)
    assert validation_errors(stage) == []
    camera_prim = stage.GetPrimAtPath("/World/Environment/Camera")
    frustum = UsdGeom.Camera(camera_prim).GetCamera(Usd.TimeCode.Default()).frustum
    corners = np.array([[x, y, z, 1] for x in (0.5, 2.5) for y in (-0.8, 1.2) for z in (-1, 1)])
    for object_world in read_animation(stage).transforms["/World/Object"]:
        for corner in corners:
            point = object_world @ corner
            assert frustum.Intersects(Gf.Vec3d(*point[:3]))
    assert [p for p in stage.Traverse() if p.HasAPI(UsdLux.LightAPI)]


def test_animations_side_by_side_copy_a_users_scene_once(tmp_path: Path) -> None:
    (tmp_path / "model").mkdir()
    scene = resolve_scene(user_model(tmp_path / "model" / "thing.usda"))
    animation = turntable_animation(frames=2)
    write_animation(animation, scene, tmp_path / "out" / "a.usda")
    copied = tmp_path / "out" / "scenes" / scene.name / "thing.usda"
    stamp = copied.stat()
    marked = copied.read_bytes().replace(b"Thing", b"THING")  # same size, same mtime
    copied.write_bytes(marked)
    os.utime(copied, ns=(stamp.st_atime_ns, stamp.st_mtime_ns))
    write_animation(animation, scene, tmp_path / "out" / "b.usda")
    assert copied.read_bytes() == marked  # left alone: a copy of the same file already
    (tmp_path / "model" / "thing.usda").touch()  # the user's file changed: copied again
    write_animation(animation, resolve_scene(tmp_path / "model" / "thing.usda"),
                    tmp_path / "out" / "c.usda")  # fmt: skip
    assert copied.read_bytes() != marked


def test_user_cameras_and_lights_stay_put_outside_the_turning_object(tmp_path: Path) -> None:
    model = user_model(tmp_path / "thing.usda", with_camera_and_light=True)
    written = write_animation(
        turntable_animation(frames=8), resolve_scene(model), tmp_path / "out" / "a.usda"
    )
    assert written.warnings == ()
    stage = open_stage(written.path)
    assert not stage.GetPrimAtPath("/World/Object/Model/Cam").IsActive()
    assert not stage.GetPrimAtPath("/World/Object/Model/Lamp").IsActive()
    cameras = [p for p in stage.Traverse() if p.IsA(UsdGeom.Camera)]
    assert [str(c.GetPath()) for c in cameras] == ["/World/Environment/Cam"]
    moving = read_animation(stage).transforms
    assert "/World/Environment/Cam" not in moving and "/World/Object/Model/Box" in moving
    position = UsdGeom.Xformable(cameras[0]).ComputeLocalToWorldTransform(3.0).ExtractTranslation()
    assert np.allclose(position, (0, 0, 12))
    assert validation_errors(stage) == []


def test_read_animation_of_any_stage() -> None:
    stage = Usd.Stage.CreateInMemory()
    parent = UsdGeom.Xform.Define(stage, "/Rig")
    spin = parent.AddRotateYOp()
    spin.Set(0.0, 0)
    spin.Set(90.0, 10)
    child = UsdGeom.Xform.Define(stage, "/Rig/Arm")
    child.AddTranslateOp().Set(Gf.Vec3d(1, 0, 0))
    still = UsdGeom.Xform.Define(stage, "/Still")
    still.AddTranslateOp().Set(Gf.Vec3d(0, 5, 0))
    slide = UsdGeom.Xform.Define(stage, "/Still/Slide")
    op = slide.AddTranslateOp()
    op.Set(Gf.Vec3d(0, 0, 0), 0)
    op.Set(Gf.Vec3d(0, 0, 4), 10)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(10)
    animation = read_animation(stage)
    assert set(animation.transforms) == {"/Rig", "/Rig/Arm", "/Still/Slide"}
    assert np.allclose(animation.time_codes, np.arange(11))
    arm = animation.transforms["/Rig/Arm"]
    assert np.allclose(arm[0] @ [0, 0, 0, 1], [1, 0, 0, 1])
    assert np.allclose(arm[10] @ [0, 0, 0, 1], [0, 0, -1, 1], atol=1e-9)  # +90° about y: x → −z
    assert np.allclose(animation.transforms["/Still/Slide"][5] @ [0, 0, 0, 1], [0, 5, 2, 1])


def test_bad_scenes_and_outputs(tmp_path: Path) -> None:
    with pytest.raises(
        SceneError, match="unknown scene 'teapot': use one of boulder, die, globe, gnomon, knot"
    ):
        resolve_scene("teapot")
    not_usd = tmp_path / "notes.usda"
    not_usd.write_text("hello")
    with pytest.raises(SceneError, match="not a USD file"):
        resolve_scene(not_usd)
    empty = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    empty.SetDefaultPrim(UsdGeom.Xform.Define(empty, "/Empty").GetPrim())
    empty.GetRootLayer().Save()
    with pytest.raises(SceneError, match="no geometry"):
        resolve_scene(tmp_path / "empty.usda")
    animation = turntable_animation(frames=4)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(UsdWriteError, match="cannot write there"):
        write_animation(animation, resolve_scene("die"), blocker / "a.usda")
    (tmp_path / "out" / "a.usda").mkdir(parents=True)  # the target is a folder: rename fails
    with pytest.raises(UsdWriteError, match="cannot write there"):
        write_animation(animation, resolve_scene("die"), tmp_path / "out" / "a.usda")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "a.usda",
        "scenes",
    ]  # no temporaries
    with pytest.raises(UsdWriteError, match=r"\.usda or \.usdc"):
        write_animation(animation, resolve_scene("die"), tmp_path / "a.obj")
    with pytest.raises(UsdWriteError, match="rotation op"):
        write_animation(
            animation, resolve_scene("die"), tmp_path / "a.usda", rotation_op="euler-XYX"
        )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["animate", "EXAMPLE", "--scene", "teapot"],
            "unknown scene 'teapot': use one of boulder, die, globe, gnomon, knot",
        ),
        (["animate", "EXAMPLE", "-o", "/proc/nowhere/a.usda"], "cannot write there"),
        (["turntable", "--usd-only", "--axis", "0,0,0"], "not zero"),
        (["turntable", "--usd-only", "--axis", "sideways"], "--axis 'sideways'"),
        (["validate", "missing.usda"], "no such file"),
        (["validate", "README.md"], "not a USD file"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(args: list[str], message: str) -> None:
    result = cli(*[str(EXAMPLES[0]) if a == "EXAMPLE" else a for a in args])
    assert result.returncode == 2, result.stdout
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in result.stderr


def test_cli_validate_and_scenes(tmp_path: Path) -> None:
    ok = cli("validate", str(ROOT / "scenes" / "knot" / "knot.usda"))
    assert ok.returncode == 0 and "0 errors" in ok.stdout
    broken = tmp_path / "broken.usda"
    broken.write_text(
        '#usda 1.0\n(\n    defaultPrim = "A"\n)\ndef Xform "A" (references = @./missing.usda@) {}\n'
    )
    bad = cli("validate", str(broken))
    assert bad.returncode == 1 and "error" in bad.stdout
    listing = cli("scenes")
    assert listing.returncode == 0
    for name, triangles in (
        ("gnomon", "1008"),
        ("die", "390"),
        ("knot", "9600"),
        ("globe", "9216"),
    ):
        assert name in listing.stdout and triangles in listing.stdout
