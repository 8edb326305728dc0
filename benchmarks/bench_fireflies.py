"""Fireflies and noise: the clamped, stratified default against Mitsuba's unbiased path tracer.

For the knot and the globe (frame 0 of a turntable, ``--size``², box filter), renders a
``--reference-spp`` frame with Mitsuba's ``path`` (unclamped: the reference), then:
  - frames at 16, 64 and 256 spp with ``path`` and independent samples (the baseline: the
    renderer before firefly control), with ``clamped_path`` (clamp 10) and independent
    samples, and with ``clamped_path`` and multi-jittered samples (the default);
  - a frame at each preset (draft, preview, final), against the baseline's 64-spp frame;
and reports for each the 99.9th percentile of the per-pixel error (largest channel) and the
RMSE against the reference, the mean brightness against the reference's (the clamp's bias),
and the seconds per frame.
Run: ``make bench`` or ``python -m benchmarks.bench_fireflies``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Usd

from benchmarks.machine import machine
from service.motion import turntable_animation
from service.render import FrameRenderer, RenderOptions
from service.render.layers import denoised_rgb
from service.render.presets import PRESETS
from service.usd import resolve_scene, write_animation

VARIANTS: dict[str, dict[str, Any]] = {
    "path, independent": {"integrator": "path", "sampler": "independent"},
    "clamped, independent": {"sampler": "independent"},
    "clamped, multijitter": {},
}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--reference-spp", type=int, default=4096)
    parser.add_argument("--scenes", default="knot,globe")
    args = parser.parse_args()
    print(f"machine: {machine()}")
    work = Path(tempfile.mkdtemp(prefix="bench-fireflies-"))
    for scene in args.scenes.split(","):
        usd = write_animation(
            turntable_animation(frames=8), resolve_scene(scene), work / scene / "a.usda"
        ).path
        stage = Usd.Stage.Open(str(usd))

        def render(
            stage: Usd.Stage = stage, seed: int = 7, **settings: Any
        ) -> tuple[np.ndarray, float, int]:
            options = RenderOptions(
                width=args.size, height=args.size, pixel_filter="box", **settings
            )
            renderer = FrameRenderer(stage, options)
            renderer.render_frame(seed)  # compile first
            began = time.perf_counter()
            frame = renderer.render_frame(seed + 1)
            pixels = denoised_rgb(frame.pixels, options) if options.denoise else frame.pixels
            return pixels[..., :3], time.perf_counter() - began, frame.spp

        reference, seconds, _ = render(
            spp=args.reference_spp, seed=1000, integrator="path", sampler="independent"
        )
        print(f"{scene}: reference {args.reference_spp} spp path, {seconds:.1f} s")
        print(f"  {'spp, integrator, sampler':28s} {HEADER}")
        against: tuple[float, float] = (0.0, 0.0)
        for spp in (16, 64, 256):
            baseline = None
            for name, settings in VARIANTS.items():
                pixels, seconds, _ = render(spp=spp, **settings)
                measured = report(f"{spp}, {name}", pixels, reference, seconds, baseline)
                baseline = baseline or measured
            if spp == 64 and baseline is not None:
                against = baseline
        print(f"  {'preset (against 64, path)':28s} {HEADER}")
        for preset, settings in PRESETS.items():
            pixels, seconds, spp = render(**settings)
            report(f"{preset} ({spp} spp)", pixels, reference, seconds, against)


HEADER = f"{'p99.9 error':>11s} {'RMSE':>7s} {'mean/ref':>8s} {'s/frame':>7s}"


def report(
    name: str,
    pixels: np.ndarray,
    reference: np.ndarray,
    seconds: float,
    baseline: tuple[float, float] | None,
) -> tuple[float, float]:
    """Print a frame's errors against the reference, and against ``baseline`` (its p99.9
    error and seconds) when given; returns its own."""
    p999 = float(np.percentile(np.abs(pixels - reference).max(axis=-1), 99.9))
    rmse = float(np.sqrt(np.mean((pixels - reference) ** 2)))
    ratio = (
        f"  ({p999 / baseline[0]:.2f}× p99.9, {seconds / baseline[1]:.2f}× time)"
        if baseline
        else ""
    )
    print(
        f"  {name:28s} {p999:11.3f} {rmse:7.4f} "
        f"{pixels.mean() / reference.mean():8.4f} {seconds:7.2f}{ratio}"
    )
    return p999, seconds


if __name__ == "__main__":
    main()
