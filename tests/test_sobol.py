"""The Owen-scrambled Sobol samplers: stratified, uniform, independent draw to draw, and (for
``zsobol``) stratified across neighbouring pixels too. Drawn through the real Mitsuba
sampler interface, the way the render loop draws them."""

from __future__ import annotations

from typing import Any

import drjit as dr
import mitsuba
import numpy as np
import pytest

from service.render.options import RenderOptions
from service.render.plugins import sampler_dict
from service.render.variant import select_variant


@pytest.fixture(scope="module")
def mi() -> Any:
    if not select_variant().startswith("llvm"):
        pytest.fail("the Sobol samplers are written over Dr.Jit's LLVM arrays")
    return mitsuba


def draws(
    mi: Any, sampler: str, spp: int, count: int, seed: int = 3, size: tuple[int, int] = (8, 8)
) -> list[np.ndarray]:
    """``count`` 2D draws of every sample of a ``size`` film: each (height, width, spp, 2)."""
    width, height = size
    options = RenderOptions(width=width, height=height, spp=spp, sampler=sampler)
    loaded = mi.load_dict({**sampler_dict(mi, options, []), "sample_count": spp})
    loaded.seed(dr.opaque(mi.UInt32, seed), width * height * spp)
    return [np.array(loaded.next_2d()).T.reshape(height, width, spp, 2) for _ in range(count)]


def is_net(points: np.ndarray) -> bool:
    """Whether 2^m points (N, 2) put one point in every box of every dyadic grid of 2^m boxes."""
    m = int(np.log2(len(points)))
    for rows in range(m + 1):
        x = np.floor(points[:, 0] * 2**rows).astype(int)
        y = np.floor(points[:, 1] * 2 ** (m - rows)).astype(int)
        if len(set(zip(x, y, strict=True))) != len(points):
            return False
    return True


@pytest.mark.parametrize("sampler", ["sobol", "zsobol"])
def test_each_pixels_samples_stratify_every_dyadic_grid_in_every_draw(
    mi: Any, sampler: str
) -> None:
    for d, points in enumerate(draws(mi, sampler, 16, 6)):
        assert all(is_net(points[y, x]) for y in range(8) for x in range(8)), (sampler, d)


@pytest.mark.parametrize("sampler", ["sobol", "zsobol"])
def test_draws_are_uniform_and_uncorrelated_with_each_other(mi: Any, sampler: str) -> None:
    first, *others = (p.reshape(-1, 2) for p in draws(mi, sampler, 16, 5, size=(16, 16)))
    for points in (first, *others):
        # 4 096 stratified points: their mean is far closer to ½ than random points' 0.0045.
        assert np.allclose(points.mean(axis=0), 0.5, atol=0.005)
        assert points.min() >= 0.0 and points.max() < 1.0
    for points in others:
        for axis in (0, 1):
            # Independent draws' correlation over 4 096 samples has a deviation of 0.016.
            assert abs(np.corrcoef(first[:, axis], points[:, axis])[0, 1]) < 0.06


def test_pixels_and_seeds_draw_different_points(mi: Any) -> None:
    (points,) = draws(mi, "sobol", 4, 1)
    assert not np.allclose(points[0, 0], points[0, 1])
    assert not np.allclose(points, draws(mi, "sobol", 4, 1, seed=4)[0])
    assert np.array_equal(points, draws(mi, "sobol", 4, 1)[0])


def test_zsobol_stratifies_the_samples_of_neighbouring_pixels_together(mi: Any) -> None:
    for d, points in enumerate(draws(mi, "zsobol", 4, 4)):
        for y in range(0, 8, 2):
            for x in range(0, 8, 2):
                block = points[y : y + 2, x : x + 2].reshape(-1, 2)
                assert is_net(block), (d, x, y)  # 16 points: one in each box of each grid
    (padded,) = draws(mi, "sobol", 4, 1)
    blocks = [padded[y : y + 2, x : x + 2].reshape(-1, 2) for y in (0, 2) for x in (0, 2)]
    assert not all(is_net(block) for block in blocks)  # not by chance


def test_any_count_is_taken_and_its_points_are_distinct(mi: Any) -> None:
    (points,) = draws(mi, "sobol", 12, 1)
    for pixel in points.reshape(-1, 12, 2):
        # 12 of a 16-point net: no two share a box of the 4 × 4 grid.
        cells = {(int(x * 4), int(y * 4)) for x, y in pixel}
        assert len(cells) == 12


@pytest.mark.parametrize("sampler", ["sobol", "zsobol"])
def test_a_loop_draws_new_dimensions_at_each_iteration(mi: Any, sampler: str) -> None:
    options = RenderOptions(width=4, height=4, spp=16, sampler=sampler)
    loaded = mi.load_dict({**sampler_dict(mi, options, []), "sample_count": 16})
    loaded.seed(dr.opaque(mi.UInt32, 1), 4 * 4 * 16)

    @dr.syntax
    def three_draws(sampler: Any) -> list[Any]:
        # Module globals: ``@dr.syntax`` runs the function again among them.
        i = mitsuba.UInt32(0)
        first, second, third = mitsuba.Float(0.0), mitsuba.Float(0.0), mitsuba.Float(0.0)
        while i < 3:
            u = sampler.next_1d()
            first = dr.select(i == 0, u, first)
            second = dr.select(i == 1, u, second)
            third = dr.select(i == 2, u, third)
            i += 1
        return [first, second, third]

    values = [np.array(v).reshape(16, 16) for v in three_draws(loaded)]
    assert not np.allclose(values[0], values[1]) and not np.allclose(values[1], values[2])
    for draw in values:  # each iteration's 16 samples of a pixel: one in each sixteenth
        assert all(len(set((pixel * 16).astype(int))) == 16 for pixel in draw)
