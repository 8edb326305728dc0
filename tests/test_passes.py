"""The adaptive pass loop over a synthetic render pass: no Mitsuba, so its stopping rules
and its noise estimate are checked against noise whose size is known exactly."""

from __future__ import annotations

import numpy as np
import pytest

from service.render.noise import MIN_PASSES, PASS_SPP, pass_noise
from service.render.options import RenderOptions
from service.render.passes import adaptive_frame, pass_seed

MEAN = 0.5
SIGMA = 0.4  # one sample's standard deviation, per pixel and channel


class NoisyPass:
    """A render pass whose pixels are ``MEAN`` plus Gaussian noise of one sample's
    ``SIGMA`` over the samples taken; records the seeds and sample counts it was asked for."""

    def __init__(self, size: int = 32) -> None:
        self.size = size
        self.calls: list[tuple[int, int]] = []
        self.pixels: list[np.ndarray] = []

    def __call__(self, seed: int, spp: int) -> np.ndarray:
        self.calls.append((seed, spp))
        rng = np.random.default_rng(seed)
        rgb = MEAN + rng.normal(0.0, SIGMA / np.sqrt(spp), (self.size, self.size, 3))
        alpha = np.ones((self.size, self.size, 1))
        pixels = np.concatenate([rgb, alpha], axis=-1).astype(np.float32)
        self.pixels.append(pixels)
        return pixels


def options(**settings: object) -> RenderOptions:
    return RenderOptions(width=32, height=32, **settings)  # type: ignore[arg-type]


@pytest.mark.parametrize("target", [0.05, 0.02])
def test_a_noise_target_stops_once_the_estimate_meets_it_and_the_estimate_is_true(
    target: float,
) -> None:
    render = NoisyPass()
    rendered = adaptive_frame(render, 7, options(spp=4096, noise=target))
    passes = len(render.calls)
    assert rendered.noise is not None and rendered.noise <= target
    assert passes >= MIN_PASSES and passes % 2 == 0
    assert rendered.spp == passes * PASS_SPP
    # The relative RMS error the frame really has, against the known mean.
    true = float(np.sqrt(np.mean(np.square(rendered.pixels[..., :3] - MEAN))) / MEAN)
    assert true == pytest.approx(rendered.noise, rel=0.15)
    # It stopped at the first pair whose estimate met the target: two fewer passes had not.
    if passes > MIN_PASSES:
        earlier = np.stack([p[..., :3].astype(np.float64) for p in render.pixels[:-2]])
        estimate = pass_noise(earlier.sum(axis=0), np.square(earlier).sum(axis=0), passes - 2)
        assert estimate > target


def test_each_pass_has_its_own_seed_and_frames_differ() -> None:
    render = NoisyPass()
    adaptive_frame(render, 3, options(spp=64, noise=0.001))
    seeds = [seed for seed, _ in render.calls]
    assert seeds == [pass_seed(3, n) for n in range(len(seeds))]
    assert len(set(seeds)) == len(seeds)
    assert pass_seed(4, 0) not in seeds


def test_the_sample_count_caps_an_unmet_target() -> None:
    render = NoisyPass()
    rendered = adaptive_frame(render, 0, options(spp=32, noise=0.0001))
    assert rendered.spp <= 32
    assert rendered.spp == len(render.calls) * PASS_SPP == 32
    assert rendered.noise is not None and rendered.noise > 0.0001


def test_a_time_budget_of_nothing_stops_after_the_first_pair() -> None:
    render = NoisyPass()
    rendered = adaptive_frame(render, 0, options(spp=4096, time_budget_s=1e-9))
    assert len(render.calls) == 2
    assert rendered.spp == 2 * PASS_SPP
    assert rendered.pixels.shape == (32, 32, 4)
    assert rendered.pixels.dtype == np.float32
