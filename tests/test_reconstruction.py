"""The default integrator's pixels gathered from its samples are those Mitsuba's film splats."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd

from service.render import FrameRenderer, RenderOptions
from service.render.plugins import integrator_dict
from service.render.reconstruction import stores


def gathered_and_splatted(
    stage: Usd.Stage, options: RenderOptions, split: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """One frame of the clamped path, as it renders and through Mitsuba's own render."""
    renderer = FrameRenderer(stage, options)
    mi, scene = renderer.mi, renderer.translation.scene
    settings = {**integrator_dict(mi, options, []), "split": split}
    gathering, splatting = (mi.load_dict({**settings, "gather": g}) for g in (True, False))
    sensor = scene.sensors()[0]
    assert stores(sensor, options.samples, 4 + len(gathering.aov_names()))
    gathered, splatted = (
        np.asarray(mi.render(scene, integrator=i, spp=options.samples, seed=3))
        for i in (gathering, splatting)
    )
    return gathered, splatted


# Not square, so that a width taken for a height shows; the Gaussian reaches 2 pixels, the
# box none (Mitsuba's film puts its samples at their pixel's corner).
@pytest.mark.parametrize("pixel_filter", ["tent", "gaussian", "box"])
def test_the_pixels_gathered_from_the_samples_are_the_films(
    knot_stage: Usd.Stage, pixel_filter: str
) -> None:
    options = RenderOptions(width=37, height=22, spp=8, pixel_filter=pixel_filter)  # type: ignore[arg-type]
    gathered, splatted = gathered_and_splatted(knot_stage, options)
    assert gathered.shape == splatted.shape == (22, 37, 4)
    assert splatted[..., :3].mean() > 0.05  # a lit frame, not two black ones
    np.testing.assert_allclose(gathered, splatted, atol=1e-5)


def test_the_aovs_are_gathered_as_the_film_filters_them(knot_stage: Usd.Stage) -> None:
    options = RenderOptions(width=24, height=16, spp=4)
    gathered, splatted = gathered_and_splatted(knot_stage, options, split=True)
    assert gathered.shape[-1] == splatted.shape[-1] > 4
    np.testing.assert_allclose(gathered, splatted, atol=1e-5)


def test_a_frame_too_large_to_hold_goes_through_the_film(knot_stage: Usd.Stage) -> None:
    renderer = FrameRenderer(knot_stage, RenderOptions(width=64, height=64, spp=4))
    sensor = renderer.translation.scene.sensors()[0]
    assert stores(sensor, 64, 4)
    assert not stores(sensor, 1 << 12, 4)  # 64² × 4096 samples × 6 floats: over the bound
    # One sample a pixel, but 45 sums a pixel sends: 2048² pixels hold 214 M floats.
    large = FrameRenderer(knot_stage, RenderOptions(width=2048, height=2048, spp=1))
    assert not stores(large.translation.scene.sensors()[0], 1, 4)
    # A box reaches no neighbour: one sum a channel, so the bound is the samples'.
    box = FrameRenderer(
        knot_stage, RenderOptions(width=2048, height=2048, spp=1, pixel_filter="box")
    )
    assert stores(box.translation.scene.sensors()[0], 1, 4)
