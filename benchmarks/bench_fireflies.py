"""Fireflies: the clamped path tracer against Mitsuba's unbiased one, by per-pixel error.

For the knot and the globe (frame 0 of a turntable, ``--size``², box filter), renders a
``--reference-spp`` frame with Mitsuba's ``path`` (unclamped: the reference), then frames at
16, 64 and 256 spp with ``path`` (the baseline) and with ``clamped_path`` (clamp 10), and
reports for each the 99.9th percentile of the per-pixel error (largest channel) and the RMSE
against the reference, the mean brightness against the reference's (the clamp's bias), and
the seconds per frame.
Run: ``make bench`` or ``python -m benchmarks.bench_fireflies``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from pxr import Usd

from service.motion import turntable_animation
from service.render import FrameRenderer, RenderOptions
from service.usd import resolve_scene, write_animation

INTEGRATORS = {"path": {"integrator": "path"}, "clamped_path": {}}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--reference-spp", type=int, default=4096)
    parser.add_argument("--scenes", default="knot,globe")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-fireflies-"))
    for scene in args.scenes.split(","):
        usd = write_animation(
            turntable_animation(frames=8), resolve_scene(scene), work / scene / "a.usda"
        ).path
        stage = Usd.Stage.Open(str(usd))

        def render(
            spp: int, seed: int, stage: Usd.Stage = stage, **settings: object
        ) -> tuple[np.ndarray, float]:
            options = RenderOptions(
                width=args.size,
                height=args.size,
                spp=spp,
                pixel_filter="box",
                **settings,  # type: ignore[arg-type]
            )
            renderer = FrameRenderer(stage, options)
            renderer.render(seed)  # compile first
            began = time.perf_counter()
            pixels = renderer.render(seed + 1)[..., :3]
            return pixels, time.perf_counter() - began

        reference, seconds = render(args.reference_spp, 1000, integrator="path")
        print(f"{scene}: reference {args.reference_spp} spp path, {seconds:.1f} s")
        print(
            f"  {'integrator':13s} {'spp':>4s} {'p99.9 error':>11s} {'RMSE':>7s} {'mean/ref':>8s} {'s/frame':>7s}"
        )
        for spp in (16, 64, 256):
            baseline = None
            for name, settings in INTEGRATORS.items():
                pixels, seconds = render(spp, 7, **settings)
                error = np.abs(pixels - reference).max(axis=-1)
                p999 = float(np.percentile(error, 99.9))
                rmse = float(np.sqrt(np.mean((pixels - reference) ** 2)))
                ratio = "" if baseline is None else f"  ({p999 / baseline:.2f}× path's p99.9)"
                baseline = p999 if baseline is None else baseline
                print(
                    f"  {name:13s} {spp:4d} {p999:11.3f} {rmse:7.4f} "
                    f"{pixels.mean() / reference.mean():8.4f} {seconds:7.2f}{ratio}"
                )


if __name__ == "__main__":
    main()
