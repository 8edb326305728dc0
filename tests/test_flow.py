"""Optical flow checked by warping: each pixel the flow says is seen in the next frame lands on
the same mesh there, and on its colour far closer than without the flow; what it says is
hidden, is. On a drag, a turntable over its ground and an orbit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Usd

from service.datasets.flow import HIDDEN, NOTHING, SEEN, FlowFrame, flow, read_flo, write_flows
from service.jobs.admission import Limits, admit_drag
from service.motion import animation_from_plan, turntable_animation
from service.motion.orbits import orbit_directions
from service.render import RenderOptions, render_animation
from service.usd import resolve_scene, write_animation, write_orbit

from .helpers import cli

SIZE = 96
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def write_motion(kind: str, folder: Path) -> Path:
    scene = resolve_scene("gnomon")
    if kind == "orbit":
        directions = orbit_directions("spiral", 12, elevation_deg=(0.0, 60.0))
        return write_orbit(directions, scene, folder / "a.usda").path
    if kind == "turntable":
        animation = turntable_animation(frames=24, axis=(0.0, 1.0, 0.0), degrees=360.0, fps=24.0)
    else:
        text = (EXAMPLES / "flick-spin.json").read_text()
        plan, _ = admit_drag(text, fps=24.0, tolerance_deg=0.1, limits=Limits())
        animation = animation_from_plan(plan, fps=24.0)
    return write_animation(animation, scene, folder / "a.usda").path


def layers(path: Path) -> tuple[np.ndarray, np.ndarray]:
    buffer = oiio.ImageBuf(str(path))
    pixels = np.asarray(buffer.get_pixels(oiio.FLOAT), dtype=np.float64)
    names = list(buffer.spec().channelnames)
    return pixels[..., :3], np.rint(pixels[..., names.index("id")]).astype(int)


def bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``image`` at continuous pixel coordinates (pixel centres at +0.5)."""
    x, y = np.clip(x - 0.5, 0, image.shape[1] - 1.001), np.clip(y - 0.5, 0, image.shape[0] - 1.001)
    x0, y0 = x.astype(int), y.astype(int)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    top = image[y0, x0] * (1 - fx) + image[y0, x0 + 1] * fx
    bottom = image[y0 + 1, x0] * (1 - fx) + image[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


@pytest.mark.parametrize("kind", ["drag", "turntable", "orbit"])
def test_flow_warps_each_frame_onto_the_next(kind: str, tmp_path: Path) -> None:
    usd = write_motion(kind, tmp_path)
    options = RenderOptions(
        width=SIZE, height=SIZE, spp=16, max_depth=3, aovs=("depth", "instance")
    )
    render_animation(Usd.Stage.Open(str(usd)), tmp_path / "frames", options, frames=[0, 1, 2])
    paths = [tmp_path / "frames" / f"frame.{n:04d}.exr" for n in range(3)]
    frames = [FlowFrame.read(p) for p in paths]
    for a, b in ((0, 1), (1, 0), (1, 2)):
        vectors, mask = flow(frames[a], frames[b])
        (colour, ids), (next_colour, next_ids) = layers(paths[a]), layers(paths[b])
        rows, columns = np.indices(ids.shape)
        seen = mask == SEEN
        assert ((mask == NOTHING) == (ids == 0)).all()
        moving = seen & (np.linalg.norm(vectors, axis=-1) > 1.0)
        assert seen.sum() > 100 and moving.sum() > 30
        x, y = columns + 0.5 + vectors[..., 0], rows + 0.5 + vectors[..., 1]
        landed = next_ids[y.astype(int).clip(0, SIZE - 1), x.astype(int).clip(0, SIZE - 1)]
        padded = np.pad(ids, 1, mode="edge")
        interior = seen & np.all([padded[1 + dy : 1 + dy + SIZE, 1 + dx : 1 + dx + SIZE] == ids
                                  for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1))], axis=0)  # fmt: skip
        assert (landed[interior] == ids[interior]).mean() > 0.99, (kind, a, b)
        warped = np.abs(bilinear(next_colour, x, y) - colour)[moving].mean()
        still = np.abs(next_colour - colour)[moving].mean()
        assert warped < 0.5 * still, (kind, a, b, warped, still)
        hidden = (mask == HIDDEN) & (x >= 0) & (x < SIZE) & (y >= 0) & (y < SIZE)
        if hidden.sum() > 10:  # what is hidden lands on another mesh or on nothing, mostly
            assert (landed[hidden] != ids[hidden]).mean() > 0.5, (kind, a, b)
        if kind == "turntable":  # the still ground does not move under a still camera
            ground = seen & ~frames[a].model
            assert ground.any() and np.abs(vectors[ground]).max() < 1e-3
    out = cli("flow", str(tmp_path / "frames"), "-o", str(tmp_path / "flow"))
    assert out.returncode == 0, out.stderr
    forward = read_flo(tmp_path / "flow" / "flow" / "forward_0000.flo")
    assert np.allclose(forward, flow(frames[0], frames[1])[0])
    assert (tmp_path / "flow" / "flow" / "backward_0002.png").is_file()


def test_flow_needs_depth_and_ids(tmp_path: Path) -> None:
    usd = write_motion("orbit", tmp_path)
    options = RenderOptions(width=8, height=8, spp=1, aovs=("depth",))
    render_animation(Usd.Stage.Open(str(usd)), tmp_path / "frames", options, frames=[0, 1])
    with pytest.raises(ValueError, match="no id channel: render with --aov depth,instance"):
        write_flows(sorted((tmp_path / "frames").glob("*.exr")), tmp_path)
    refused = cli("flow", str(tmp_path / "frames"), "-o", str(tmp_path / "flow"))
    assert refused.returncode == 2 and "no id channel" in refused.stderr
