"""The preview mesh the web page draws: simplified, faithful, coloured, seen through the render's camera."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdLux
from scipy.spatial import cKDTree

from service.render import RenderOptions, select_variant, translate_stage
from service.rotation import matrix_from_quaternion
from service.usd import Scene, shipped_scenes
from service.usd.geometry import usd_matrix
from service.usd.preview import key_light_direction, preview_mesh

SCENES = sorted(shipped_scenes())


def signed_volume(points: np.ndarray, triangles: np.ndarray) -> float:
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


@pytest.mark.parametrize("name", SCENES)
def test_preview_keeps_to_the_budget_and_the_shape(name: str) -> None:
    scene = shipped_scenes()[name]
    full = preview_mesh(scene, max_triangles=10**6)
    small = preview_mesh(scene, max_triangles=600)
    assert full.source_triangles == scene.triangle_count() + 2  # + the ground
    # Welding drops only the slivers of a UV sphere's poles.
    assert 0.9 * full.source_triangles <= full.triangles <= full.source_triangles
    # A target, not a bound: the simplifier stops where a collapse would fold the surface.
    assert small.triangles <= 1.2 * 600
    assert small.triangles < full.triangles or full.triangles <= 600
    model = [p for p in small.parts if p.moving]
    assert model and all(p.path.startswith("/Scene/Model/") for p in model)
    assert [p.path for p in small.parts if not p.moving] == ["/Scene/Environment/Ground"]
    for simple, exact in zip(small.parts, full.parts, strict=True):
        assert simple.path == exact.path
        assert simple.triangles.min() >= 0 and simple.triangles.max() < len(simple.points)
        assert simple.colors.shape == simple.points.shape
        assert np.all((simple.colors >= 0.0) & (simple.colors <= 1.0))
        # Every simplified vertex lies near the surface it stands for.
        size = np.ptp(exact.points, axis=0).max()
        distance, _ = cKDTree(exact.points).query(simple.points)
        assert distance.max() < 0.08 * size, simple.path
        if simple.moving:  # closed surfaces stay wound outward, enclosing about the same volume
            volume = signed_volume(exact.points, exact.triangles)
            assert volume > 0.0
            assert signed_volume(simple.points, simple.triangles) == pytest.approx(volume, rel=0.6)


def test_preview_colours_come_from_the_materials_and_the_texture() -> None:
    gnomon = {p.path.rsplit("/", 1)[-1]: p for p in preview_mesh(shipped_scenes()["gnomon"]).parts}
    assert np.allclose(gnomon["ArrowX"].colors, [0.8, 0.06, 0.05])
    assert np.allclose(gnomon["ArrowZ"].colors, [0.05, 0.15, 0.85])
    earth = next(p for p in preview_mesh(shipped_scenes()["globe"]).parts if p.moving)
    assert earth.colors.std(axis=0).max() > 0.05  # the map, not one flat colour


@pytest.mark.parametrize("name", SCENES)
def test_preview_camera_is_the_renderers(name: str) -> None:
    scene = shipped_scenes()[name]
    preview = preview_mesh(scene)
    select_variant()
    rendered = translate_stage(scene.stage, RenderOptions(width=8, height=8, spp=1)).camera
    assert preview.camera.prim_path == rendered.prim_path == "/Scene/Environment/Camera"
    assert np.allclose(preview.camera.to_world, rendered.to_world)
    assert preview.camera.fov_x_deg == pytest.approx(rendered.fov_x_deg)
    q = preview.camera_orientation()
    assert np.isclose(np.linalg.norm(q), 1.0)
    assert np.allclose(matrix_from_quaternion(q), rendered.to_world[:3, :3], atol=1e-6)
    # The camera looks at the model: its centre is in front of the lens, near the view axis.
    low, high = scene.bounds()
    to_model = (low + high) / 2 - rendered.to_world[:3, 3]
    forward = -rendered.to_world[:3, 2]
    cosine = to_model @ forward / np.linalg.norm(to_model)
    assert cosine > np.cos(np.radians(rendered.fov_x_deg / 2))


def test_preview_skips_invisible_prims(tmp_path: Path) -> None:
    copy = tmp_path / "die.usda"
    shipped_scenes()["die"].stage.Export(str(copy))
    stage = Usd.Stage.Open(str(copy))
    UsdGeom.Imageable(stage.GetPrimAtPath("/Scene/Model/Pips")).MakeInvisible()
    stage.Save()
    scene = Scene("die", copy, model_prim="/Scene/Model", environment_prim="/Scene/Environment")
    paths = [p.path for p in preview_mesh(scene).parts]
    assert paths == ["/Scene/Model/Body", "/Scene/Environment/Ground"]


def test_key_light_is_the_distant_light_else_the_first_placed_light() -> None:
    stage = shipped_scenes()["knot"].stage
    cache = UsdGeom.XformCache()
    key = key_light_direction(stage, cache)
    assert key is not None
    shines = usd_matrix(
        cache.GetLocalToWorldTransform(stage.GetPrimAtPath("/Scene/Environment/Key"))
    )
    assert np.allclose(key, -(shines[:3, :3] @ [0.0, 0.0, -1.0]))  # toward it, against its beam
    assert preview_mesh(shipped_scenes()["knot"]).light_direction == pytest.approx(key)
    stage = Usd.Stage.CreateInMemory()
    assert key_light_direction(stage, UsdGeom.XformCache()) is None
    UsdLux.DomeLight.Define(stage, "/Sky")
    assert key_light_direction(stage, UsdGeom.XformCache()) is None  # a dome has no direction
    UsdLux.SphereLight.Define(stage, "/Bulb").AddTranslateOp().Set((0.0, 3.0, 4.0))
    assert key_light_direction(stage, UsdGeom.XformCache()) == pytest.approx([0.0, 0.6, 0.8])


def test_a_scan_of_a_quarter_million_triangles_is_clustered_then_simplified(
    tmp_path: Path,
) -> None:
    from service.usd import resolve_scene

    from .scans import write_scan

    made = write_scan(250_000, tmp_path / "scan.usdc")
    scene = resolve_scene(tmp_path / "scan.usdc")
    preview = preview_mesh(scene, max_triangles=4000)
    assert preview.source_triangles == made
    (part,) = preview.parts
    assert 0.5 * 4000 <= len(part.triangles) <= 1.2 * 4000
    assert part.triangles.max() < len(part.points) and part.colors.shape == part.points.shape
    exact = scene.stage.GetPrimAtPath("/Scan/Mesh")
    points = np.asarray(UsdGeom.Mesh(exact).GetPointsAttr().Get(), dtype=np.float64)
    distance, _ = cKDTree(points).query(part.points)
    assert distance.max() < 0.02 * np.ptp(points, axis=0).max()  # on the surface
    indices = np.asarray(UsdGeom.Mesh(exact).GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    volume = signed_volume(points, indices)
    assert signed_volume(part.points, part.triangles) == pytest.approx(volume, rel=0.1)
