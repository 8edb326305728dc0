"""Lighting and randomisation: a shipped sky lights the dome, each view draws its own dome turn,
key light and camera from a seed, the dataset records every value, and one view rendered
again from its record alone gives its image; another seed gives other views."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Usd
from pydantic import ValidationError

from service.datasets import export_dataset
from service.jobs.admission import Limits
from service.jobs.models import JobCreate
from service.jobs.steps.motion import write_motion
from service.render import render_animation
from service.usd import resolve_scene

SIZE = 64
RANDOM = {
    "environment_rotation_deg": [0, 360],
    "key_azimuth_deg": [-180, 180],
    "key_elevation_deg": [10, 80],
    "key_intensity": [1, 4],
    "key_temperature_k": [2500, 9000],
    "camera_distance": [0.9, 1.3],
    "focal_length": [0.9, 1.1],
}


def job(
    folder: Path, lighting: dict[str, Any], scene: str = "gnomon", **source: Any
) -> tuple[Path, JobCreate]:
    """The job's USD written as the runner writes it, and its frames rendered."""
    body = {"scene": scene, "lighting": lighting, "dataset": {"points": 50, "format": ["nerfstudio"]},
            "render": {"width": SIZE, "height": SIZE, "spp": 64, "max_depth": 3}, **source}  # fmt: skip
    request = JobCreate.model_validate(body)
    folder.mkdir(parents=True)
    write_motion("test", request, resolve_scene(scene), folder, Limits())
    stage = Usd.Stage.Open(str(folder / "animation.usda"))
    render_animation(stage, folder / "frames", request.render_options())
    export_dataset(folder / "frames", folder / "animation.usda", folder / "dataset", points=50,
                   formats=["nerfstudio"])  # fmt: skip
    return folder, request


def rgba(path: Path) -> np.ndarray:
    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT))[..., :4]


def test_each_view_draws_its_lighting_and_camera_and_one_renders_again_from_its_record(
    tmp_path: Path,
) -> None:
    orbit = {"orbit": {"views": 4, "pattern": "ring", "elevation_deg": [20, 20]}}
    lighting = {"sky": "sunset", "background": "environment", "randomize": {"seed": 3, **RANDOM}}
    first, _ = job(tmp_path / "a", lighting, **orbit)
    again, _ = job(tmp_path / "b", lighting, **orbit)
    other, _ = job(tmp_path / "c", {**lighting, "randomize": {"seed": 4, **RANDOM}}, **orbit)
    frames = json.loads((first / "dataset" / "transforms.json").read_text())["frames"]
    records = [f["lighting"] for f in frames]
    assert set(records[0]) == {
        "environment_rotation_deg",
        "key_direction",
        "key_intensity",
        "key_color",
    }
    assert len({r["key_intensity"] for r in records}) == 4  # each view its own
    for n in range(4):  # the same seed, the same views; another seed, other views
        name = f"frame.{n:04d}.exr"
        assert np.allclose(rgba(first / "frames" / name), rgba(again / "frames" / name), atol=1e-3)
        assert not np.allclose(
            rgba(first / "frames" / name), rgba(other / "frames" / name), atol=0.05
        )
    eyes = np.array([np.array(f["transform_matrix"])[:3, 3] for f in frames])
    assert np.ptp(np.linalg.norm(eyes, axis=1)) > 0.05  # the camera distance varies
    assert len({f.get("fl_x", 0) for f in frames}) > 1  # and the focal length
    assert rgba(first / "frames" / "frame.0000.exr")[0, 0, :3].sum() > 0  # the sky is seen
    # View 2 alone, from its record: its camera as a views job, its lighting as per_view.
    view = {
        key: frames[2][key]
        for key in ("transform_matrix", "fl_x", "cx", "cy", "w", "h")
        if key in frames[2]
    }
    shared = json.loads((first / "dataset" / "transforms.json").read_text())
    single = {
        "nerfstudio": {**{k: shared[k] for k in ("fl_x", "cx", "cy", "w", "h")}, "frames": [view]}
    }
    alone, _ = job(
        tmp_path / "d",
        {"sky": "sunset", "background": "environment", "per_view": [records[2]]},
        views=single,
    )
    original, rendered = (
        rgba(first / "frames" / "frame.0002.exr"),
        rgba(alone / "frames" / "frame.0000.exr"),
    )
    noise = np.abs(
        rgba(first / "frames" / "frame.0002.exr") - rgba(other / "frames" / "frame.0002.exr")
    ).mean()
    assert np.abs(original - rendered).mean() < 0.25 * noise  # its own seed differs: noise only


def test_a_shipped_sky_lights_the_model(tmp_path: Path) -> None:
    orbit = {"orbit": {"views": 1, "pattern": "ring", "elevation_deg": [20, 20]}}
    found = {}
    for name, sky, strength in (("studio", "studio", 4.0), ("sunset", "sunset", 4.0),
                                ("dark", "sunset", 0.0)):  # fmt: skip
        folder, _ = job(
            tmp_path / name, {"sky": sky, "environment_strength": strength}, "die", **orbit
        )
        found[name] = rgba(folder / "frames" / "frame.0000.exr")
    studio, sunset, dark = found["studio"], found["sunset"], found["dark"]
    seen = studio[..., 3] > 0.99
    assert seen.sum() > 200 and (studio[..., 3] == sunset[..., 3]).all()
    warmth = lambda image: image[seen][:, 0].mean() / image[seen][:, 2].mean()  # noqa: E731
    assert warmth(sunset) > 1.2 * warmth(studio)  # the sunset's warm light on the same die
    assert dark[seen][:, :3].mean() < 0.5 * sunset[seen][:, :3].mean()  # the dome's own light
    assert (studio[studio[..., 3] == 0][:, :3] == 0).all()  # transparent by default


@pytest.mark.parametrize(
    ("lighting", "source", "message"),
    [
        ({"randomize": {"key_intensity": [4, 1]}}, "orbit", "reversed"),
        ({"randomize": {"key_elevation_deg": [0, 120]}}, "orbit", "outside"),
        ({"randomize": {"camera_distance": [1, 2]}}, "turntable", "need an orbit or views"),
        ({"per_view": [{"key_intensity": 1.0}]}, "orbit", "1 views for 2 frames"),
        ({"sky": "moon"}, "orbit", "lighting.sky"),
        ({"randomize": {}, "per_view": []}, "orbit", "not both"),
    ],
)
def test_bad_lighting_is_refused_naming_the_field(
    lighting: dict, source: str, message: str
) -> None:
    motion = {"orbit": {"views": 2}} if source == "orbit" else {"turntable": {"frames": 2}}
    with pytest.raises(ValidationError, match=message):
        JobCreate.model_validate({"scene": "gnomon", "lighting": lighting, **motion})
