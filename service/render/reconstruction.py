"""A frame's pixels reconstructed from its samples by gathering, not by atomic splats.

Mitsuba's film adds each sample, weighted by the pixel filter, into every pixel the filter
reaches: for the default tent (radius 1.25 px) 3×3 pixels × 5 channels, 45 scatter-adds a
sample. On the LLVM backend the samples of a SIMD packet are the same pixel's, so the adds
conflict and run one lane at a time: 12–14 % of a knot frame at 256², 64 spp.

Here the frame's kernel stores each sample's values and its place in its pixel instead, and a
second kernel, one lane per pixel, sums its own samples' weighted values for each pixel its
filter reaches, in registers; each pixel then adds what its neighbours sent it. The sums are
the film's, so the pixels are the same (to float rounding); the sampler, the rays and the
order of the sampler's draws are those of Mitsuba's ``SamplingIntegrator.render``.

The samples are held in memory, so a frame that would hold more than :data:`MAX_STORED`
floats goes through Mitsuba's film instead. A box filter gathers too (each pixel its own
samples): 1.09× at 256², 64 spp, the same at 4 spp.
"""

from __future__ import annotations

import math
from typing import Any

import drjit
import mitsuba

__all__ = ["MAX_STORED", "reconstruct", "render_by_gathering", "stores"]

# Typed Any: Dr.Jit's types depend on the variant chosen at run time.
dr: Any = drjit
mi: Any = mitsuba

#: The most floats a frame may hold (256 MiB): 256², 64 spp and RGBA take 28 M.
MAX_STORED = 1 << 26


def stores(sensor: Any, spp: int, channels: int) -> bool:
    """Whether a frame of ``spp`` samples a pixel and ``channels`` values a sample is
    reconstructed here: a film of the whole frame, and within :data:`MAX_STORED` the samples
    (their values and places) and the sums each pixel sends (a value and a weight for each
    pixel its filter reaches)."""
    film = sensor.film()
    pixels = math.prod(film.crop_size())
    taps = len(_taps(film.rfilter()))
    stored = pixels * (spp * (channels + 2) + taps * (channels + 1))
    return tuple(film.crop_offset()) == (0, 0) and not film.sample_border() and stored <= MAX_STORED


def _taps(rfilter: Any) -> list[tuple[int, int]]:
    """The pixels a sample's filter reaches, as offsets (dx, dy) from its own, rows first."""
    reach = math.ceil(rfilter.radius() - 0.5)
    offsets = range(-reach, reach + 1)
    return [(dx, dy) for dy in offsets for dx in offsets]


def render_by_gathering(integrator: Any, scene: Any, sensor: Any, seed: Any, spp: int) -> Any:
    """What Mitsuba's ``SamplingIntegrator.render`` returns (a developed ``TensorXf``, H × W
    × channels), rendered with ``integrator.sample`` and reconstructed by :func:`reconstruct`."""
    film = sensor.film()
    width, height = (int(c) for c in film.crop_size())
    sampler = sensor.sampler().clone()
    sampler.set_sample_count(spp)
    sampler.set_samples_per_wavefront(spp)
    count = width * height * spp
    sampler.seed(seed, count)
    pixel = dr.arange(mi.UInt32, count) // dr.opaque(mi.UInt32, spp)
    row = pixel // width
    corner = mi.Vector2f(mi.Float(pixel - row * width), mi.Float(row))
    # The draws in Mitsuba's order: the place in the pixel, the aperture, the time.
    place = corner + sampler.next_2d()
    aperture = sampler.next_2d() if sensor.needs_aperture_sample() else mi.Point2f(0.5)
    time = mi.Float(sensor.shutter_open())
    if sensor.shutter_open_time() > 0:
        time += sampler.next_1d() * sensor.shutter_open_time()
    scale = mi.ScalarVector2f(1.0 / width, 1.0 / height)
    ray, ray_weight = sensor.sample_ray_differential(time, 0.0, place * scale, aperture)
    ray.scale_differential(1.0 / math.sqrt(spp))
    radiance, valid, aovs = integrator.sample(scene, sampler, ray, sensor.get_medium(), True)
    radiance *= ray_weight
    values = [radiance.x, radiance.y, radiance.z, dr.select(valid, 1.0, 0.0), *aovs]
    return reconstruct(values, place - corner, (width, height), spp, film.rfilter())


def reconstruct(
    values: list[Any], within: Any, size: tuple[int, int], spp: int, rfilter: Any
) -> Any:
    """The filtered image of samples, as Mitsuba's film develops it.

    Parameters
    ----------
    values : list of Float, each (W·H·spp,)
        Each channel's value of each sample, a pixel's ``spp`` samples consecutive.
    within : Vector2f, (W·H·spp,)
        Each sample's place in its pixel, in [0, 1)².
    size : (int, int)
        Width and height.
    rfilter : mi.ReconstructionFilter

    Returns
    -------
    TensorXf, (H, W, channels)
        Each pixel's filter-weighted mean of the samples its filter reaches (0 where none).
    """
    width, height = size
    pixels = width * height
    taps = _taps(rfilter)
    dr.eval(values, within)
    sent = _sent(values, within, spp, pixels, rfilter, taps)
    dr.eval(sent)
    # Each pixel takes from each neighbour what that neighbour's samples sent its way.
    pixel = dr.arange(mi.UInt32, pixels)
    x, y = mi.Int32(pixel % width), mi.Int32(pixel // width)
    received = [mi.Float(0.0) for _ in range(len(values) + 1)]
    for tap, (dx, dy) in enumerate(taps):
        sx, sy = x - dx, y - dy
        inside = (sx >= 0) & (sx < width) & (sy >= 0) & (sy < height)
        source = mi.UInt32(sy * width + sx)
        for c, total in enumerate(sent[tap]):
            received[c] += dr.gather(mi.Float, total, source, inside)
    weight = received[-1]
    scale = dr.select(weight > 0.0, dr.rcp(weight), 0.0)
    channels = len(values)
    image = dr.zeros(mi.Float, pixels * channels)
    for c in range(channels):
        dr.scatter(image, received[c] * scale, pixel * channels + c)
    return mi.TensorXf(image, shape=(height, width, channels))


@dr.syntax
def _sent(
    values: list[Any], within: Any, spp: int, pixels: int, rfilter: Any, taps: list[tuple[int, int]]
) -> list[list[Any]]:
    """For each tap (a neighbour at dx, dy) the weighted sums a pixel's samples send it: one
    per channel, then the weights' sum. One lane a pixel, its samples in a loop."""
    pixel = dr.arange(mi.UInt32, pixels)
    offsets = sorted({tap[0] for tap in taps})
    sums = [mi.Float(0.0) for _ in range(len(taps) * (len(values) + 1))]
    k = mi.UInt32(0)
    while k < spp:
        sample = pixel * spp + k
        value = [dr.gather(mi.Float, channel, sample) for channel in values]
        u = dr.gather(mi.Float, within.x, sample)
        v = dr.gather(mi.Float, within.y, sample)
        # A neighbour's centre lies at (d + 0.5) from the pixel's corner.
        wx = {d: rfilter.eval(d + 0.5 - u) for d in offsets}
        wy = {d: rfilter.eval(d + 0.5 - v) for d in offsets}
        n = 0
        for tap in taps:  # @dr.syntax takes a loop's target as one name
            weight = wy[tap[1]] * wx[tap[0]]
            for channel in value:
                sums[n] += channel * weight
                n += 1
            sums[n] += weight
            n += 1
        k += 1
    size = len(values) + 1
    return [sums[t * size : (t + 1) * size] for t in range(len(taps))]
