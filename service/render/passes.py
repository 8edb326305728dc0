"""The adaptive pass loop: a frame rendered in passes until its estimated noise, its time
budget or its sample count says stop.

It is a function over a render pass (``seed, spp → pixels``), so that it runs without
Mitsuba: the renderer hands it :meth:`~service.render.renderer.FrameRenderer.render_pass`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .layers import Image, denoised_rgb
from .noise import MIN_PASSES, PASS_SPP, pass_noise, relative_noise
from .options import RenderOptions

__all__ = ["RenderPass", "Rendered", "adaptive_frame", "pass_seed"]

#: ``(seed, spp) → (H, W, C)`` float32 pixels: one pass of a frame.
RenderPass = Callable[[int, int], Image]


def pass_seed(index: int, number: int) -> int:
    """A 32-bit seed for pass ``number`` of frame ``index``, through MurmurHash3's finaliser.

    Seeds a fixed step apart (``a·index + b·pass``) gave passes whose noise was correlated,
    so that their average converged more slowly than its estimate said.
    """
    h = (index * 0x9E3779B1 + number * 0x85EBCA77 + 0x165667B1) & 0xFFFFFFFF
    for shift, multiplier in ((16, 0x85EBCA6B), (13, 0xC2B2AE35)):
        h ^= h >> shift
        h = (h * multiplier) & 0xFFFFFFFF
    return h ^ (h >> 16)


@dataclass(frozen=True)
class Rendered:
    """A frame's pixels, the samples they took, and their estimated relative RMS error (None
    when a fixed sample count was asked for)."""

    pixels: Image
    spp: int
    noise: float | None


def adaptive_frame(render_pass: RenderPass, index: int, options: RenderOptions) -> Rendered:
    """Frame ``index`` by passes of
    :data:`~service.render.noise.PASS_SPP` until the noise target (from
    :data:`~service.render.noise.MIN_PASSES` passes on), the time budget or ``spp`` is
    reached, whichever comes first. The noise is estimated from the passes' spread
    (:func:`~service.render.noise.pass_noise`) after each pair.

    With ``denoise``, the target holds for the denoised frame: the two halves (even and
    odd passes) are denoised and compared, and the ratio of their difference to the
    plain halves' scales the estimate. OIDN costs more than a pass, so it runs only
    where the estimate, scaled by the last ratio, says the target is met; the first pair
    is always compared, to learn it.
    """
    per_pass = max(1, min(PASS_SPP, options.spp // 2))
    began = time.perf_counter()
    halves = [np.zeros(0), np.zeros(0)]
    squares = np.zeros((options.height, options.width, 3))
    passes = 0
    gain: float | None = None  # denoised noise / plain noise, at the last comparison
    while True:
        seed = pass_seed(index, passes)
        pixels = render_pass(seed, per_pass).astype(np.float64)
        half = passes % 2
        halves[half] = pixels if passes < 2 else halves[half] + pixels
        squares += np.square(pixels[..., :3])
        passes += 1
        if half == 0:
            continue
        noise = pass_noise(halves[0][..., :3] + halves[1][..., :3], squares, passes)
        if options.denoise and (
            gain is None or (options.noise is not None and noise * gain <= options.noise)
        ):
            pairs = passes // 2
            a, b = halves[0] / pairs, halves[1] / pairs
            plain = relative_noise(a[..., :3], b[..., :3])
            denoised = relative_noise(denoised_rgb(a, options), denoised_rgb(b, options))
            gain = denoised / plain if plain > 0 else 1.0
        if gain is not None:
            noise *= gain  # the estimate on the denoised frame's terms
        spent = time.perf_counter() - began
        if (
            (options.noise is not None and noise <= options.noise and passes >= MIN_PASSES)
            or (options.time_budget_s is not None and spent >= options.time_budget_s)
            or (passes + 2) * per_pass > options.spp
        ):
            frame = ((halves[0] + halves[1]) / passes).astype(np.float32)
            return Rendered(frame, passes * per_pass, noise)
