"""Instance ids, class labels and object coordinates agree with the depth pass pixel for pixel:
an id exactly where a surface is seen, object coordinates that lift back onto the surface
through the model's turn, labels from a mapping and from USD's semantics schema."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Usd, UsdGeom, UsdSemantics

from service.datasets import export_dataset
from service.motion import turntable_animation
from service.motion.orbits import orbit_directions
from service.render import RenderOptions, render_animation
from service.usd import read_animation, resolve_scene, write_animation, write_orbit

SIZE = 48
AOVS = ("depth", "position", "instance", "object")


def channels(path: Path) -> dict[str, np.ndarray]:
    buffer = oiio.ImageBuf(str(path))
    pixels = np.asarray(buffer.get_pixels(oiio.FLOAT), dtype=np.float64)
    return {name: pixels[..., k] for k, name in enumerate(buffer.spec().channelnames)}


def png(path: Path) -> np.ndarray:
    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.UINT16))


def test_ids_and_object_coordinates_follow_the_turning_model_pixel_for_pixel(
    tmp_path: Path,
) -> None:
    """A turntable of the gnomon over its ground: every pixel that sees a surface has the id of
    its mesh and no other does; the model's object coordinates, taken back through that
    frame's turn, land on the surface the position pass saw; the ground has none."""
    animation = turntable_animation(frames=3, axis=(0.0, 1.0, 0.0), degrees=120.0, fps=24.0)
    usd = write_animation(animation, resolve_scene("gnomon"), tmp_path / "turn.usda").path
    stage = Usd.Stage.Open(str(usd))
    options = RenderOptions(width=SIZE, height=SIZE, spp=1, max_depth=2, aovs=AOVS)
    render_animation(stage, tmp_path / "frames", options)
    turns = read_animation(stage, [0, 1, 2]).transforms["/World/Object"]
    box = (
        UsdGeom.BBoxCache(0, [UsdGeom.Tokens.default_])
        .ComputeUntransformedBound(stage.GetPrimAtPath("/World/Object"))
        .ComputeAlignedRange()
    )
    lower, upper = np.array(box.GetMin()), np.array(box.GetMax())
    diagonal = np.linalg.norm(upper - lower)
    for n in range(3):
        frame = tmp_path / "frames" / f"frame.{n:04d}.exr"
        layers = channels(frame)
        named = json.loads(
            oiio.ImageInput.open(str(frame)).spec().get_string_attribute("arcball:instances")
        )
        ids = np.rint(layers["id"]).astype(int)
        assert ((ids > 0) == (layers["Z"] > 0)).all()  # pixel for pixel
        paths = {named[str(i)] for i in np.unique(ids[ids > 0])}
        assert "/World/Environment/Ground" in paths and "/World/Object/Model/ArrowX" in paths
        model = np.isin(ids, [int(k) for k, p in named.items() if p.startswith("/World/Object/")])
        nocs = np.stack([layers[f"object.{a}"] for a in "XYZ"], axis=-1)
        assert (nocs[~model] == 0).all() and (nocs[model] >= 0).all() and (nocs[model] <= 1).all()
        local = (nocs[model] - 0.5) * diagonal + (lower + upper) / 2
        world = local @ turns[n][:3, :3].T + turns[n][:3, 3]
        position = np.stack([layers[f"P.{a}"] for a in "XYZ"], axis=-1)[model]
        assert np.abs(world - position).max() < 1e-4 * diagonal


@pytest.fixture(scope="module")
def labelled(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A user's USD of two cubes, one labelled ``crate`` by USD's semantics schema."""
    folder = tmp_path_factory.mktemp("labelled")
    stage = Usd.Stage.CreateNew(str(folder / "crates.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    root = UsdGeom.Xform.Define(stage, "/Crates")
    stage.SetDefaultPrim(root.GetPrim())
    for name, x in (("Left", -0.6), ("Right", 0.6)):
        cube = UsdGeom.Cube.Define(stage, f"/Crates/{name}")
        cube.CreateSizeAttr(0.8)
        cube.AddTranslateOp().Set(Gf.Vec3d(x, 0.0, 0.0))
    labels = UsdSemantics.LabelsAPI.Apply(stage.GetPrimAtPath("/Crates/Left"), "class")
    labels.CreateLabelsAttr().Set(["crate"])
    stage.GetRootLayer().Save()
    return folder / "crates.usda"


def test_labels_come_from_the_schema_and_from_a_mapping_and_cover_their_meshes(
    labelled: Path, tmp_path: Path
) -> None:
    directions = orbit_directions("ring", 3, elevation_deg=(20.0, 20.0))
    usd = write_orbit(directions, resolve_scene(str(labelled)), tmp_path / "orbit.usda").path
    options = RenderOptions(
        width=SIZE, height=SIZE, spp=1, max_depth=2, aovs=("depth", "instance", "object")
    )
    render_animation(Usd.Stage.Open(str(usd)), tmp_path / "frames", options)
    mapping = {"/World/Object/Model/Right": "barrel"}
    export_dataset(tmp_path / "frames", usd, tmp_path / "dataset", points=10, semantics=mapping)
    out = tmp_path / "dataset"
    names = {int(k): v for k, v in json.loads((out / "semantics.json").read_text()).items()}
    instances = {int(k): v for k, v in json.loads((out / "instances.json").read_text()).items()}
    assert sorted(names.values()) == ["barrel", "crate"]
    transforms = json.loads((out / "transforms.json").read_text())
    for frame in transforms["frames"]:
        ids, classes = (
            png(out / frame["instance_file_path"]),
            png(out / frame["semantic_file_path"]),
        )
        nocs = png(out / frame["nocs_file_path"])
        depth = png(out / frame["depth_file_path"])
        assert ((ids[..., 0] > 0) == (depth[..., 0] > 0)).all()
        assert ((classes[..., 0] > 0) == (ids[..., 0] > 0)).all()  # both cubes are labelled
        for number, path in instances.items():
            where = ids[..., 0] == number
            expected = "crate" if path.endswith("/Left") else "barrel"
            assert where.any() and {names[c] for c in np.unique(classes[where][..., 0])} == {
                expected
            }
        assert (nocs[ids[..., 0] == 0] == 0).all() and (
            nocs[ids[..., 0] > 0].max(axis=-1) > 0
        ).all()
