"""Mitsuba renders of USD animations: tiny, real, and checked against geometry."""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Usd, UsdGeom

from service.motion import animation_from_drag, parse_drag_path, turntable_animation
from service.render import (
    SAMPLERS,
    FrameRenderer,
    RenderOptions,
    parse_frame_range,
    render_animation,
    samples_taken,
    variant,
)
from service.render.integrators import CLAMPED_PATH, SPLIT_PARTS, register_integrators
from service.render.noise import pass_noise, relative_noise
from service.render.options import PIXEL_FILTERS
from service.render.output import read_png
from service.render.plugins import integrator_dict, sampler_dict
from service.render.presets import DEFAULT_PRESET, preset_settings
from service.render.translate import VERTEX_MOVES_PER_SAMPLE
from service.render.variant import DEFAULT_VARIANT, probe_variant, select_variant
from service.rotation import (
    angle_between,
    matrix_from_quaternion,
    quaternion_from_axis_angle,
    rotate_vectors,
)
from service.usd import animated_prims, read_animation, resolve_scene, write_animation
from service.usd.geometry import mesh_arrays

from .helpers import ROOT, cli, cli_process

TINY = RenderOptions(width=64, height=64, spp=4, max_depth=3)


def read_exr(path: Path) -> tuple[np.ndarray, oiio.ImageSpec]:
    image = oiio.ImageInput.open(str(path))
    assert image is not None, oiio.geterror()
    try:
        return image.read_image(format=oiio.FLOAT), image.spec()
    finally:
        image.close()


def channel(pixels: np.ndarray, spec: oiio.ImageSpec, name: str) -> np.ndarray:
    return pixels[..., list(spec.channelnames).index(name)]


@pytest.fixture(scope="module")
def tilted_turntable(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("turntable")
    animation = turntable_animation(frames=8, axis=(1.0, 1.0, 0.2), degrees=360)
    return write_animation(animation, resolve_scene("gnomon"), folder / "animation.usda").path


def project(
    camera_to_world: np.ndarray, fov_x_deg: float, point: np.ndarray, size: int
) -> np.ndarray:
    """Pixel (x right, y down) of a world point seen by a USD-style camera (looking down −Z)."""
    p = np.linalg.inv(camera_to_world) @ np.append(point, 1.0)
    scale = math.tan(math.radians(fov_x_deg) / 2)
    ndc = p[:2] / (-p[2]) / scale
    return np.array([(ndc[0] + 1) / 2 * size, (1 - ndc[1]) / 2 * size])


def test_frames_are_written_with_metadata_and_the_object_turns(
    tmp_path: Path, tilted_turntable: Path
) -> None:
    stage = Usd.Stage.Open(str(tilted_turntable))
    options = RenderOptions(width=128, height=128, spp=8, max_depth=3, aovs=("albedo",))
    result = render_animation(stage, tmp_path, options)
    assert [f.index for f in result.frames] == list(range(8))
    animation = turntable_animation(frames=8, axis=(1.0, 1.0, 0.2), degrees=360)
    camera = FrameRenderer(stage, options).translation.camera
    for frame, expected in zip(result.frames, animation.frame_orientations, strict=True):
        pixels, spec = read_exr(frame.path)
        assert spec.format == oiio.HALF and spec.get_string_attribute("compression") == "zip"
        assert spec.get_int_attribute("arcball:frame") == frame.index
        assert math.isclose(
            spec.get_float_attribute("arcball:time"), frame.index / 24, rel_tol=1e-6
        )
        assert spec.get_int_attribute("arcball:spp") == 8
        assert spec.get_string_attribute("arcball:variant") == result.variant
        assert spec.get_string_attribute("arcball:renderer").startswith("Mitsuba 3")
        stored = np.array(
            [float(c) for c in spec.get_string_attribute("arcball:orientation").split()]
        )
        assert angle_between(stored, expected) < 1e-6
        assert np.isfinite(pixels).all() and pixels[..., :3].max() > 0.05
        # The red arrow's tip is the red pixel farthest from the hub, where projection says.
        albedo = np.stack([channel(pixels, spec, f"albedo.{c}") for c in "RGB"], axis=-1)
        red = (albedo[..., 0] > 0.5) & (albedo[..., 1] < 0.2) & (albedo[..., 2] < 0.2)
        tip = project(
            camera.to_world, camera.fov_x_deg, rotate_vectors(expected, [0.9, 0.0, 0.0]), 128
        )
        hub = project(camera.to_world, camera.fov_x_deg, np.zeros(3), 128)
        ys, xs = np.nonzero(red)
        assert len(xs) > 5
        pixels_xy = np.column_stack([xs + 0.5, ys + 0.5])
        farthest = pixels_xy[np.argmax(np.linalg.norm(pixels_xy - hub, axis=1))]
        assert np.linalg.norm(farthest - tip) < 4.0, (frame.index, farthest, tip)


@pytest.fixture(params=["instance", "vertices"])
def moves_by(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """How the moving mesh moves: as an instance, or vertex by vertex (what a small mesh in
    a frame of many samples does)."""
    ratio = 0.0 if request.param == "instance" else 1e9
    monkeypatch.setattr("service.render.translate.VERTEX_MOVES_PER_SAMPLE", ratio)
    return str(request.param)


def moved_by_vertices(renderer: FrameRenderer) -> bool:
    return all(mesh.points is not None for mesh in renderer.translation.moving)


def test_a_small_moving_mesh_moves_its_vertices_only_where_a_frame_takes_many_samples(
    tilted_turntable: Path,
) -> None:
    # The gnomon's moving meshes are about a hundred triangles each: too many to build again
    # for 16² frames of 4 samples, few against a 256² frame's 64 samples a pixel.
    stage = Usd.Stage.Open(str(tilted_turntable))
    tiny, large = (
        FrameRenderer(stage, replace(TINY, width=size, height=size, spp=spp))
        for size, spp in ((16, 4), (256, 64))
    )
    for mesh in tiny.translation.moving:
        counts = UsdGeom.Mesh(stage.GetPrimAtPath(mesh.prim_path)).GetFaceVertexCountsAttr()
        triangles = int(np.sum(np.asarray(counts.Get()) - 2))
        assert 16 * 16 * 4 < triangles / VERTEX_MOVES_PER_SAMPLE < 256 * 256 * 64, triangles
    assert tiny.translation.moving and not moved_by_vertices(tiny)
    assert large.translation.moving and moved_by_vertices(large)


def test_no_kernel_is_compiled_after_the_first_frame(tilted_turntable: Path, moves_by: str) -> None:
    import drjit as dr

    stage = Usd.Stage.Open(str(tilted_turntable))
    renderer = FrameRenderer(stage, TINY)
    assert moved_by_vertices(renderer) == (moves_by == "vertices")
    if not renderer.variant.startswith("llvm"):
        pytest.fail(
            f"the LLVM variant should run here (make installs libllvm19), got {renderer.variant}"
        )

    animation = read_animation(stage)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        for index in range(4):
            if index == 1:
                dr.kernel_history()  # forget frame 0, which compiles everything once
            renderer.move({p: m[index] for p, m in animation.transforms.items()})
            renderer.render(index)
        kernels = [k for k in dr.kernel_history() if k.get("type") == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert kernels, "rendering frames 1-3 launched no kernel at all"
    assert all(k["cache_hit"] for k in kernels), [
        k.get("hash") for k in kernels if not k["cache_hit"]
    ]


def still_at(stage: Usd.Stage, time_code: float) -> Usd.Stage:
    """A copy of ``stage`` with every animated prim held still as it is at ``time_code``."""
    copy = Usd.Stage.CreateInMemory()
    copy.GetRootLayer().TransferContent(stage.Flatten())
    for prim in animated_prims(copy):
        xformable = UsdGeom.Xformable(prim)
        local = xformable.GetLocalTransformation(Usd.TimeCode(time_code))
        xformable.ClearXformOpOrder()
        xformable.AddTransformOp().Set(local)
    return copy


def test_a_moved_frame_is_the_frame_of_its_pose_held_still(
    tilted_turntable: Path, moves_by: str
) -> None:
    # Moving meshes are instances moved by their transforms, or small meshes moved vertex by
    # vertex: the frame must be what the same pose renders with its triangles placed in
    # world space.
    stage = Usd.Stage.Open(str(tilted_turntable))
    options = RenderOptions(width=64, height=64, spp=16, max_depth=3, aovs=("instance",))

    moving = FrameRenderer(stage, options)
    assert moving.translation.moving
    assert moved_by_vertices(moving) == (moves_by == "vertices")
    code = stage.GetStartTimeCode() + 3
    transforms = read_animation(stage, [code]).transforms
    moving.move({path: m[0] for path, m in transforms.items()})
    moved = moving.render(5)
    still = FrameRenderer(still_at(stage, code), options)
    assert not still.translation.moving
    held = still.render(5)
    assert not np.allclose(moved, FrameRenderer(stage, options).render(5), atol=0.05)
    close = np.isclose(moved, held, atol=1e-3).all(axis=-1)
    assert close.mean() > 0.99, close.mean()  # a ray may graze an edge either way
    assert np.abs(moved - held).mean() < 1e-3


def cube_model(path: Path) -> Path:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Model")
    stage.SetDefaultPrim(root.GetPrim())
    cube = UsdGeom.Cube.Define(stage, "/Model/Cube")
    cube.CreateSizeAttr(1.0)
    cube.CreateExtentAttr([(-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)])
    cube.CreateDisplayColorAttr([Gf.Vec3f(0.2, 0.6, 0.3)])
    stage.GetRootLayer().Save()
    return path


def test_alpha_covers_the_model_and_aovs_are_plausible(tmp_path: Path) -> None:
    model = cube_model(tmp_path / "cube.usda")
    animation = turntable_animation(frames=2, axis=(1, 1, 0), degrees=90)
    usd = write_animation(animation, resolve_scene(model), tmp_path / "out" / "a.usda").path
    options = RenderOptions(
        width=64,
        height=64,
        spp=8,
        max_depth=3,
        aovs=("depth", "normal", "albedo", "position"),
        float32=True,
    )
    result = render_animation(Usd.Stage.Open(str(usd)), tmp_path / "frames", options, [1])
    pixels, spec = read_exr(result.frames[0].path)
    assert spec.format == oiio.FLOAT
    assert list(spec.channelnames)[:4] == ["R", "G", "B", "A"]
    assert set(spec.channelnames) == {
        "R",
        "G",
        "B",
        "A",
        "Z",
        "N.X",
        "N.Y",
        "N.Z",
        "albedo.R",
        "albedo.G",
        "albedo.B",
        "P.X",
        "P.Y",
        "P.Z",
    }
    alpha, depth = channel(pixels, spec, "A"), channel(pixels, spec, "Z")
    inside, outside = alpha > 0.999, alpha == 0.0
    assert 0.1 < inside.mean() < 0.9 and outside.mean() > 0.1
    assert np.all(depth[outside] == 0.0) and np.all(depth[inside] > 0.0)
    seen = depth > 0  # the pixels whose centre sees the cube, edge pixels among them
    assert seen[(alpha > 0) & (alpha < 1)].any() and not seen[outside].any()
    normal = np.stack([channel(pixels, spec, f"N.{c}") for c in "XYZ"], axis=-1)
    assert np.allclose(np.linalg.norm(normal[seen], axis=-1), 1.0, atol=1e-3)  # no blends
    albedo = np.stack([channel(pixels, spec, f"albedo.{c}") for c in "RGB"], axis=-1)
    assert np.allclose(albedo[inside].mean(axis=0), [0.2, 0.6, 0.3], atol=0.02)
    # Every seen pixel, lifted through the camera by its depth (the distance along the view
    # axis), lands on the cube's surface where its position says.
    camera = FrameRenderer(Usd.Stage.Open(str(usd)), TINY).translation.camera
    focal = 32 / math.tan(math.radians(camera.fov_x_deg) / 2)
    rows, columns = np.nonzero(seen)
    z = depth[seen]
    lifted_camera = np.stack(
        [(columns + 0.5 - 32) / focal * z, -(rows + 0.5 - 32) / focal * z, -z, np.ones_like(z)]
    )
    lifted = (camera.to_world @ lifted_camera)[:3].T
    position = np.stack([channel(pixels, spec, f"P.{c}") for c in "XYZ"], axis=-1)
    assert np.allclose(lifted, position[seen], atol=2e-4)
    on_cube = lifted @ matrix_from_quaternion(result.frames[0].orientation)  # the cube's axes
    assert np.allclose(np.abs(on_cube).max(axis=1), 0.5, atol=2e-4)
    # Each normal is its face's (where a pixel's centre falls on an edge, either face's).
    ranked = np.sort(np.abs(on_cube), axis=1)
    off_edges = ranked[:, 1] < 0.5 - 1e-4
    local_normal = normal[seen] @ matrix_from_quaternion(result.frames[0].orientation)
    face = np.argmax(np.abs(on_cube), axis=1)
    assert off_edges.mean() > 0.95
    assert np.all((np.argmax(np.abs(local_normal), axis=1) == face)[off_edges])


def test_depth_increases_away_from_the_camera(tmp_path: Path, tilted_turntable: Path) -> None:
    options = RenderOptions(width=64, height=64, spp=4, max_depth=2, aovs=("depth",))
    result = render_animation(Usd.Stage.Open(str(tilted_turntable)), tmp_path, options, [0])
    pixels, spec = read_exr(result.frames[0].path)
    depth, alpha = channel(pixels, spec, "Z")[:, 2], channel(pixels, spec, "A")[:, 2]
    column = depth[alpha > 0.999]  # the ground, left of the gnomon: far at the top
    assert len(column) > 40
    assert np.all(column[:-1] >= column[1:] - 1e-3) and column[0] > column[-1] + 0.5


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_denoising_gets_closer_to_the_reference(tmp_path: Path, tilted_turntable: Path) -> None:
    stage = Usd.Stage.Open(str(tilted_turntable))
    base = {"width": 64, "height": 64, "max_depth": 3}
    # One sample: with each light connected, four already leave OIDN little to remove.
    noisy = render_animation(
        stage, tmp_path / "noisy", RenderOptions(spp=1, **base, aovs=("albedo",)), [2]
    )
    clean = render_animation(
        stage, tmp_path / "clean", RenderOptions(spp=1, denoise=True, **base), [2]
    )
    reference = render_animation(stage, tmp_path / "ref", RenderOptions(spp=512, **base), [2])
    images = [read_exr(r.frames[0].path)[0][..., :3] for r in (noisy, clean, reference)]
    assert rmse(images[1], images[2]) < 0.7 * rmse(images[0], images[2])
    assert read_exr(clean.frames[0].path)[1].nchannels == 4  # guides are not kept unless asked


def test_previews(tmp_path: Path, tilted_turntable: Path) -> None:
    result = render_animation(
        Usd.Stage.Open(str(tilted_turntable)),
        tmp_path,
        RenderOptions(width=48, height=48, spp=2, png=True),
        [0, 1, 2],
        preview=True,
    )
    names = ["contact-sheet.png", "preview.gif", "preview.mp4"]
    assert [p.name for p in result.previews] == names
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "preview.mp4"))
    video = imageio_ffmpeg.read_frames(str(tmp_path / "preview.mp4"))
    meta = next(video)
    assert frames == 3 and meta["codec"] == "h264" and meta["size"] == (48, 48)
    # The video's frames are the PNGs', as lossy H.264 (4:2:0 chroma) keeps a noisy image.
    first = np.frombuffer(next(video), np.uint8).reshape(48, 48, 3).astype(int)
    video.close()
    png = oiio.ImageBuf(str(tmp_path / "frame.0000.png")).get_pixels(oiio.UINT8).astype(int)
    assert np.abs(first - png).mean() < 10
    assert np.allclose(first.mean(axis=(0, 1)), png.mean(axis=(0, 1)), atol=3)
    png = oiio.ImageInput.open(str(tmp_path / "frame.0001.png"))
    assert png.spec().width == 48 and png.spec().nchannels == 3
    png.close()
    gif = oiio.ImageInput.open(str(tmp_path / "preview.gif"))
    subimages = 0
    while gif.seek_subimage(subimages, 0):
        subimages += 1
    gif.close()
    assert subimages == 3
    sheet = oiio.ImageBuf(str(tmp_path / "contact-sheet.png"))
    assert sheet.spec().width == 3 * 48 and sheet.spec().height > 48


def test_mesh_translation_handles_polygons_winding_and_face_varying(tmp_path: Path) -> None:
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    mesh.CreatePointsAttr(
        [(0, 0, 0), (1, 0, 0), (1.3, 0.8, 0), (0.5, 1.3, 0), (-0.3, 0.8, 0), (0, 0, 1)]
    )
    mesh.CreateFaceVertexCountsAttr([5, 3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3, 4, 0, 5, 1])
    shared = mesh_arrays(mesh)
    assert shared.faces.shape == (4, 3) and len(shared.points) == 6
    assert shared.faces[0].tolist() == [0, 1, 2]
    normal = np.cross(*(shared.points[shared.faces[0, 1:]] - shared.points[shared.faces[0, 0]]))
    assert normal[2] > 0  # right-handed, counter-clockwise: +z
    mesh.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
    assert mesh_arrays(mesh).faces[0].tolist() == [0, 2, 1]
    mesh.CreateNormalsAttr([(0, 0, 1)] * 8)
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
    unwelded = mesh_arrays(mesh)
    assert (
        len(unwelded.points) == 8
        and unwelded.normals is not None
        and unwelded.normals.shape == (8, 3)
    )
    assert np.allclose(unwelded.points[unwelded.faces[3]], [(0, 0, 0), (1, 0, 0), (0, 0, 1)])


def test_frame_ranges() -> None:
    assert parse_frame_range(None, 3) == [0, 1, 2]
    assert parse_frame_range("0-2,5,4", 6) == [0, 1, 2, 4, 5]
    for bad, message in (
        ("0-10", "outside"),
        ("3-1", "backwards"),
        ("a", "use N"),
        ("-1", "use N"),
    ):
        with pytest.raises(ValueError, match=message):
            parse_frame_range(bad, 6)


def test_llvm_probe_fails_cleanly_without_llvm() -> None:
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
    assert probe_variant("llvm_ad_rgb")
    saved = os.environ["DRJIT_LIBLLVM_PATH"]
    os.environ["DRJIT_LIBLLVM_PATH"] = "/nonexistent/libLLVM.so"
    try:
        assert not probe_variant("llvm_ad_rgb")
    finally:
        os.environ["DRJIT_LIBLLVM_PATH"] = saved


def test_a_passed_llvm_probe_is_remembered_for_its_library_and_mitsuba(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
    probed: list[str] = []
    monkeypatch.setattr(variant, "probe_variant", lambda v: probed.append(v) or probe_variant(v))
    assert variant._probe_remembered("llvm_ad_rgb", "3.9.1")
    assert variant._probe_remembered("llvm_ad_rgb", "3.9.1")
    assert len(probed) == 1, "the second process would probe again"
    assert variant._probe_remembered("llvm_ad_rgb", "3.10.0")  # another Mitsuba: probed
    assert len(probed) == 2
    broken = tmp_path / "libLLVM.so"
    broken.write_bytes(b"not a library")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(broken))
    assert not variant._probe_remembered("llvm_ad_rgb", "3.9.1")
    assert not variant._probe_remembered("llvm_ad_rgb", "3.9.1")  # a failure is not kept
    assert len(probed) == 4


def test_fallback_to_scalar_with_a_warning(tmp_path: Path, tilted_turntable: Path) -> None:
    env = {**os.environ, "DRJIT_LIBLLVM_PATH": "/nonexistent/libLLVM.so"}
    result = cli_process(
        "render",
        str(tilted_turntable),
        "-o",
        str(tmp_path),
        "--width",
        "16",
        "--height",
        "16",
        "--spp",
        "1",
        "--frames",
        "0",
        env=env,
    )
    assert result.returncode == 0, result.stderr
    assert "rendering with scalar_rgb" in result.stderr and "scalar_rgb" in result.stdout
    assert (
        read_exr(tmp_path / "frame.0000.exr")[1].get_string_attribute("arcball:variant")
        == "scalar_rgb"
    )


def test_make_runs_the_whole_job(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = cli(
        "make",
        str(ROOT / "examples" / "flick-spin.json"),
        "--scene",
        "die",
        "-o",
        str(out),
        "--width",
        "32",
        "--height",
        "32",
        "--spp",
        "2",
        "--compare-modes",
    )
    assert result.returncode == 0, result.stderr
    drag = parse_drag_path((ROOT / "examples" / "flick-spin.json").read_text())
    frames = len(animation_from_drag(drag).frame_times)
    assert len(list((out / "frames").glob("frame.*.exr"))) == frames
    assert len(list((out / "frames").glob("frame.*.png"))) == frames
    for preview in ("contact-sheet.png", "preview.gif", "preview.mp4"):
        assert (out / "frames" / preview).is_file()
    assert (out / "animation.usda").is_file()
    sheet = read_png(out / "compare-modes.png")  # 4 rows of 32-px tiles under 14-px labels
    assert sheet.shape[:2] == (4 * (32 + 14), min(frames, 8) * 32)
    assert {p.name for p in out.glob("compare-*.usda")} == {
        f"compare-{mode}.usda" for mode in ("shoemake", "sphere", "bell", "holroyd")
    }


def test_turntable_renders_by_default(tmp_path: Path) -> None:
    result = cli(
        "turntable",
        "--scene",
        "globe",
        "--frames",
        "3",
        "-o",
        str(tmp_path),
        "--width",
        "24",
        "--height",
        "24",
        "--spp",
        "1",
    )
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "frames").glob("*.exr")) == [
        "frame.0000.exr",
        "frame.0001.exr",
        "frame.0002.exr",
    ]


def test_render_orientation_follows_a_drag(tmp_path: Path) -> None:
    drag = parse_drag_path((ROOT / "examples" / "slow-stroke.json").read_text())
    animation = animation_from_drag(drag)
    usd = write_animation(animation, resolve_scene("gnomon"), tmp_path / "a.usda").path
    result = render_animation(
        Usd.Stage.Open(str(usd)), tmp_path / "f", TINY, [0, len(animation.frame_times) - 1]
    )
    for frame in result.frames:
        stored = np.array(
            [
                float(c)
                for c in read_exr(frame.path)[1].get_string_attribute("arcball:orientation").split()
            ]
        )
        assert angle_between(stored, animation.frame_orientations[frame.index]) < 1e-6
    assert (
        angle_between(
            np.array(result.frames[-1].orientation), quaternion_from_axis_angle([0, 1, 0], 0.0)
        )
        > 0.5
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--frames", "0-99"], "outside the animation's frames 0-7"),
        (["--width", "0"], "width must be between 1 and 4096"),
        (["--height", "5000"], "height must be between 1 and 4096"),
        (["--spp", "0"], "spp must be between 1 and 65536"),
        (["--spp", "70000"], "spp must be between 1 and 65536"),
        (["--aov", "depth,motion"], "unknown AOV 'motion'"),
    ],
)
def test_bad_render_input_exits_2(
    tmp_path: Path, tilted_turntable: Path, args: list[str], message: str
) -> None:
    result = cli("render", str(tilted_turntable), "-o", str(tmp_path), *args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in result.stderr


def test_stage_without_camera_or_geometry_exits_2(tmp_path: Path) -> None:
    stage = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/Nothing").GetPrim())
    stage.GetRootLayer().Save()
    result = cli("render", str(tmp_path / "empty.usda"), "-o", str(tmp_path / "f"))
    assert result.returncode == 2 and "no camera and no geometry" in result.stderr
    assert "Traceback" not in result.stderr


def test_previews_come_from_thumbnails_read_one_at_a_time(tmp_path: Path) -> None:
    from service.render.output import (
        MAX_SHEET_TILES,
        sheet_indices,
        thumbnail,
        write_png,
        write_previews,
    )

    shown = sheet_indices(2000)
    assert len(shown) == MAX_SHEET_TILES and shown[0] == 0 and shown[-1] == 1999
    assert sheet_indices(5) == [0, 1, 2, 3, 4]
    frame = np.zeros((300, 480, 3), dtype=np.uint8)
    frame[:, :240] = 255  # left half white
    small = thumbnail(frame)
    assert small.shape == (100, 160, 3) and small[50, 40, 0] == 255 and small[50, 120, 0] == 0
    paths = []
    for i in range(100):
        paths.append(tmp_path / f"t{i}.png")
        write_png(paths[-1], np.full((20, 30, 3), i, dtype=np.uint8))
    sheet, gif, mp4 = write_previews(tmp_path, paths, [str(i) for i in range(100)], fps=24)
    spec = oiio.ImageInput.open(str(sheet)).spec()
    assert spec.width == 8 * 30  # 64 tiles in 8 columns, not 100
    animated = oiio.ImageInput.open(str(gif))
    frames = 0
    while animated.seek_subimage(frames, 0):
        frames += 1
    animated.close()
    assert frames == 100
    assert imageio_ffmpeg.count_frames_and_secs(str(mp4))[0] == 100  # from the thumbnails


def knot_frame(stage: Usd.Stage, spp: int, seed: int, **settings: object) -> np.ndarray:
    options = RenderOptions(width=64, height=64, spp=spp, pixel_filter="box", **settings)  # type: ignore[arg-type]
    return FrameRenderer(stage, options).render(seed)[..., :3]


def test_clamped_path_without_clamping_renders_what_mitsubas_path_does(
    knot_stage: Usd.Stage,
) -> None:
    ours = knot_frame(
        knot_stage, 16, 3, integrator="clamped_path", clamp_indirect=0.0, light_sampling="uniform"
    )
    mitsubas = knot_frame(knot_stage, 16, 3, integrator="path")
    assert np.allclose(ours, mitsubas, atol=1e-4)


def test_connecting_each_delta_light_renders_what_path_does_with_less_noise(
    knot_stage: Usd.Stage,
) -> None:
    reference = knot_frame(knot_stage, 1024, 99, integrator="path")
    unclamped = {"clamp_indirect": 0.0, "sampler": "independent"}
    converged = knot_frame(knot_stage, 256, 5, **unclamped)
    assert abs(converged.mean() / reference.mean() - 1.0) < 0.005  # unbiased: path's image
    uniform = knot_frame(knot_stage, 64, 1, **unclamped, light_sampling="uniform")
    each_delta = knot_frame(knot_stage, 64, 1, **unclamped)
    assert rmse(each_delta, reference) < 0.8 * rmse(uniform, reference), (
        rmse(each_delta, reference),
        rmse(uniform, reference),
    )


def test_clamped_path_renders_a_scene_without_lights_black() -> None:
    # Each light sample shares a call of the BSDF with the bounce: with none, the bounce
    # is still sampled (Mitsuba scenes need no emitter; ours always get a sky).
    select_variant(DEFAULT_VARIANT)
    import mitsuba as mi

    register_integrators()
    sensor = {
        "type": "perspective",
        "to_world": mi.ScalarTransform4f().look_at([0, 0, 4], [0, 0, 0], [0, 1, 0]),
        "film": {"type": "hdrfilm", "width": 8, "height": 8},
    }
    scene = mi.load_dict({"type": "scene", "ball": {"type": "sphere"}, "sensor": sensor})
    integrator = mi.load_dict({"type": CLAMPED_PATH})
    pixels = np.asarray(mi.render(scene, integrator=integrator, spp=4))
    assert pixels.shape == (8, 8, 3)
    assert np.all(pixels == 0.0)


def test_the_split_parts_sum_to_the_frame_and_leave_it_as_it_is(knot_stage: Usd.Stage) -> None:
    # bench_fireflies traces a frame's worst pixels to their cause by these parts.
    options = RenderOptions(width=32, height=32, spp=8, pixel_filter="box")
    renderer = FrameRenderer(knot_stage, options)
    mi = renderer.mi
    split = mi.load_dict({**integrator_dict(mi, options, []), "split": True})
    pixels = np.asarray(mi.render(renderer.translation.scene, integrator=split, spp=8, seed=3))
    parts = pixels[..., 4:].reshape(32, 32, len(SPLIT_PARTS), 3)
    assert np.allclose(parts.sum(axis=2), pixels[..., :3], atol=1e-4)
    lit = {p for p, peak in zip(SPLIT_PARTS, parts.max(axis=(0, 1, 3)), strict=True) if peak > 0}
    assert {"direct.delta", "direct.area", "direct.environment", "indirect.delta"} <= lit, lit
    assert np.allclose(pixels[..., :3], renderer.render(3)[..., :3], atol=1e-5)


def test_the_default_integrator_replays_frozen_as_it_renders(knot_stage: Usd.Stage) -> None:
    # bench_frameloop times mi.render inside dr.freeze: a recording must be possible with
    # the knot's several area lights, and replay the frame the loop renders, moved or not.
    import drjit as dr

    renderer = FrameRenderer(knot_stage, RenderOptions(width=32, height=32, spp=4))
    mi, scene = renderer.mi, renderer.translation.scene
    assert len(scene.emitters()) >= 3  # the sun, and two lights chosen between

    @dr.freeze
    def frozen(scene: object, seed: object) -> object:
        return mi.render(scene, spp=4, seed=seed)

    transforms = read_animation(knot_stage).transforms
    for frame in range(3):
        renderer.move({path: m[frame % 2] for path, m in transforms.items()})
        plain = np.asarray(mi.render(scene, spp=4, seed=dr.opaque(mi.UInt32, frame)))
        replayed = np.asarray(frozen(scene, dr.opaque(mi.UInt32, frame)))
        np.testing.assert_allclose(replayed, plain, atol=1e-5)


def test_clamping_indirect_light_removes_fireflies(knot_stage: Usd.Stage) -> None:
    reference = knot_frame(knot_stage, 512, 99, integrator="path")
    errors = {}
    for name, settings in (
        ("path", {"integrator": "path"}),
        ("clamped", {}),
        ("no caustics", {"caustics": False}),
    ):
        frame = knot_frame(knot_stage, 16, 1, **settings)
        errors[name] = np.percentile(np.abs(frame - reference).max(axis=-1), 99.9)
        assert abs(frame.mean() / reference.mean() - 1.0) < 0.03  # a little bias, no more
    assert errors["clamped"] < 0.8 * errors["path"]
    assert errors["no caustics"] < 0.8 * errors["path"]


# The globe is within 0.05 at the 32 samples a target takes at least: its target is lower.
@pytest.mark.parametrize(("scene", "target"), [("knot", 0.1), ("globe", 0.03)])
def test_a_noise_target_is_reached_as_a_reference_measures_it(
    scene: str, target: float, tmp_path: Path
) -> None:
    written = write_animation(
        turntable_animation(frames=2), resolve_scene(scene), tmp_path / "a.usda"
    )
    stage = Usd.Stage.Open(str(written.path))
    size = {"width": 48, "height": 48}
    reference = FrameRenderer(stage, RenderOptions(**size, spp=4096, pixel_filter="box"))
    truth = reference.render(99).astype(np.float64)[..., :3]
    frame = FrameRenderer(stage, RenderOptions(**size, spp=4096, noise=target)).render_frame(0)
    assert frame.noise is not None and frame.noise <= target
    assert 8 <= frame.spp < 4096 and frame.spp % 8 == 0
    error = rmse(frame.pixels[..., :3].astype(np.float64), truth) / float(truth.mean())
    assert 0.8 <= error / target <= 1.2, (
        f"{scene}: {frame.spp} spp, {error:.4f} against the reference"
    )


def test_the_passes_spread_measures_what_two_halves_do_and_the_noise_one_knows() -> None:
    rng = np.random.default_rng(4)
    passes = rng.normal(1.0, 0.3, size=(2, 64, 64, 3))
    total, squares = passes.sum(axis=0), np.square(passes).sum(axis=0)
    assert pass_noise(total, squares, 2) == pytest.approx(relative_noise(*passes), rel=1e-12)
    passes = rng.normal(1.0, 0.3, size=(16, 64, 64, 3))  # the mean of 16 has σ 0.3 / 4
    total, squares = passes.sum(axis=0), np.square(passes).sum(axis=0)
    assert pass_noise(total, squares, 16) == pytest.approx(0.3 / 4, rel=0.02)
    assert pass_noise(np.zeros((4, 4, 3)), np.zeros((4, 4, 3)), 2) == 0.0  # black


def test_a_time_budget_stops_a_frame(tilted_turntable: Path) -> None:
    stage = Usd.Stage.Open(str(tilted_turntable))
    renderer = FrameRenderer(
        stage, RenderOptions(width=32, height=32, spp=65536, time_budget_s=0.3)
    )
    renderer.render_frame(0)  # the first pass compiles
    began = time.perf_counter()
    frame = renderer.render_frame(1)
    spent = time.perf_counter() - began
    assert 8 <= frame.spp < 65536 and frame.noise is not None
    assert 0.3 <= spent < 3.0


def test_frames_rendered_to_a_target_say_so_in_their_exr(
    tmp_path: Path, tilted_turntable: Path
) -> None:
    stage = Usd.Stage.Open(str(tilted_turntable))
    options = RenderOptions(width=32, height=32, spp=256, max_depth=3, noise=0.2)
    result = render_animation(stage, tmp_path, options, [0, 1])
    for frame in result.frames:
        _, spec = read_exr(frame.path)
        assert spec.get_int_attribute("arcball:spp") == frame.spp <= 256
        assert spec.get_float_attribute("arcball:noise") == pytest.approx(frame.noise, rel=1e-6)
        assert spec.get_float_attribute("arcball:noise_target") == pytest.approx(0.2)
        assert spec.get_string_attribute("arcball:pixel_filter") == "box"  # passes: uncorrelated
    with pytest.raises(ValueError, match="noise"):
        RenderOptions(noise=0.0)


def test_samples_taken_is_what_mitsubas_samplers_take() -> None:
    import mitsuba as mi

    select_variant()
    for sampler in SAMPLERS:
        plugin = sampler_dict(mi, RenderOptions(sampler=sampler), [])
        for spp in [*range(1, 130), 1000, 4096]:
            loaded = mi.load_dict({**plugin, "sample_count": spp})
            assert samples_taken(spp, sampler) == loaded.sample_count(), (sampler, spp)


def test_the_default_tent_filter_blurs_as_the_gaussian_on_a_smaller_footprint() -> None:
    # The tent replaced the Gaussian to splat each sample on fewer pixels, not to change the
    # picture's sharpness: its second moment, from Mitsuba's own filters, is the Gaussian's.
    import mitsuba as mi

    select_variant()
    assert RenderOptions().pixel_filter == "tent"
    filters = {name: mi.load_dict(PIXEL_FILTERS[name]) for name in ("tent", "gaussian")}
    sigma = {}
    for name, rfilter in filters.items():
        x = np.linspace(-rfilter.radius(), rfilter.radius(), 4001)
        weight = np.asarray(rfilter.eval(mi.Float(x)), dtype=np.float64)
        sigma[name] = math.sqrt(np.sum(weight * x**2) / np.sum(weight))
    assert sigma["gaussian"] == pytest.approx(0.5, rel=0.01)
    assert sigma["tent"] == pytest.approx(sigma["gaussian"], rel=0.03)
    assert filters["tent"].radius() < 0.65 * filters["gaussian"].radius()
    with pytest.raises(ValueError, match="pixel_filter must be one of tent, gaussian, box"):
        RenderOptions(pixel_filter="lanczos")


def test_stratified_samples_are_closer_to_the_reference(knot_stage: Usd.Stage) -> None:
    reference = knot_frame(knot_stage, 1024, 99, integrator="path")
    frames = {
        sampler: [knot_frame(knot_stage, 25, s, sampler=sampler) for s in (1, 2)]
        for sampler in SAMPLERS
    }
    errors = {
        sampler: np.mean([rmse(f, reference) for f in two]) for sampler, two in frames.items()
    }
    for sampler, two in frames.items():  # unbiased: the same mean as the reference's
        assert np.mean(two) == pytest.approx(reference.mean(), rel=0.01), sampler
    assert errors["multijitter"] < 0.8 * errors["independent"], errors
    assert errors["orthogonal"] < 0.8 * errors["independent"], errors  # 25 = 5²: as many
    assert errors["sobol"] < 0.8 * errors["independent"], errors
    assert errors["zsobol"] < 0.8 * errors["independent"], errors


def test_a_frame_records_the_samples_the_sampler_took(
    tmp_path: Path, tilted_turntable: Path
) -> None:
    stage = Usd.Stage.Open(str(tilted_turntable))
    options = RenderOptions(width=16, height=16, spp=7, max_depth=2)
    (frame,) = render_animation(stage, tmp_path, options, [0]).frames
    _, spec = read_exr(frame.path)
    assert frame.spp == spec.get_int_attribute("arcball:spp") == 8
    assert spec.get_string_attribute("arcball:sampler") == "multijitter"
    assert spec.get_string_attribute("arcball:pixel_filter") == "tent"


def test_a_noise_target_with_denoising_holds_for_the_denoised_frame(
    knot_stage: Usd.Stage,
) -> None:
    size = {"width": 48, "height": 48, "spp": 2048, "noise": 0.05}
    plain = FrameRenderer(knot_stage, RenderOptions(**size)).render_frame(0)
    denoised = FrameRenderer(knot_stage, RenderOptions(**size, denoise=True)).render_frame(0)
    assert plain.noise is not None and denoised.noise is not None
    assert denoised.noise <= 0.05 and plain.noise <= 0.05
    # The denoised halves differ less than the plain ones: the target comes sooner.
    assert denoised.spp < plain.spp, (denoised.spp, plain.spp)


@pytest.mark.parametrize(
    ("preset", "given", "expected"),
    [
        ("preview", {}, {"spp": 48, "max_depth": 6, "denoise": False, "noise": None}),
        ("draft", {}, {"spp": 8, "max_depth": 4, "denoise": True}),
        ("final", {"spp": 256}, {"spp": 256, "max_depth": 8, "noise": 0.02}),
        ("final", {"noise": None}, {"spp": 1024, "noise": None}),
    ],
)
def test_presets_fill_what_is_not_given(
    preset: str, given: dict[str, object], expected: dict[str, object]
) -> None:
    settings = preset_settings(preset, given)
    assert {name: settings[name] for name in expected} == expected
    if preset == DEFAULT_PRESET:  # the library's defaults are the default preset's
        defaults = RenderOptions()
        assert all(getattr(defaults, name) == value for name, value in settings.items())
    with pytest.raises(ValueError, match="unknown preset 'ultra': use one of draft, preview"):
        preset_settings("ultra", {})


def test_the_cli_renders_a_preset_and_what_overrides_it(tmp_path: Path) -> None:
    drafted = cli(
        "turntable", "--scene", "die", "--frames", "1", "--width", "16", "--height", "16",
        "--preset", "draft", "-o", str(tmp_path / "draft"),
    )  # fmt: skip
    assert drafted.returncode == 0, drafted.stderr
    assert "8 spp" in drafted.stdout
    _, spec = read_exr(tmp_path / "draft" / "frames" / "frame.0000.exr")
    assert spec.get_int_attribute("arcball:spp") == 8
    overridden = cli(
        "turntable", "--scene", "die", "--frames", "1", "--width", "16", "--height", "16",
        "--preset", "final", "--spp", "4", "--noise", "0", "--no-denoise", "-o", str(tmp_path / "f"),
    )  # fmt: skip
    assert overridden.returncode == 0, overridden.stderr
    assert "4 spp" in overridden.stdout
    refused = cli("turntable", "--preset", "ultra", "-o", str(tmp_path / "u"))
    assert refused.returncode == 2 and "unknown preset 'ultra'" in refused.stderr
