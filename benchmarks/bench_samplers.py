"""Samplers at equal sample counts: which leaves the least noise for the time it takes?

For the knot and the globe, frame 2 of a turntable at ``--size``²: a ``--reference-spp``
reference (multi-jittered, through ``--pixel-filter``, box by default), then each sampler at 25, 49 and 121 spp (squares of
primes, which every sampler here takes as asked), three seeds each. Printed: relative RMSE,
seconds a frame, and the efficiency against ``multijitter`` at the same count,
``(error² × seconds)`` of multijitter over that of the sampler: above 1, the sampler reaches a
given error sooner. Run: ``make bench`` or ``python -m benchmarks.bench_samplers``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from pxr import Usd

from benchmarks.machine import machine
from service.motion import turntable_animation
from service.render import SAMPLERS, FrameRenderer, RenderOptions
from service.usd import read_animation, resolve_scene, write_animation

COUNTS = (25, 49, 121)
SEEDS = (1, 2, 3)
FRAME = 2


def placed(stage: Usd.Stage, options: RenderOptions) -> FrameRenderer:
    renderer = FrameRenderer(stage, options)
    motion = read_animation(stage, [stage.GetStartTimeCode() + FRAME])
    renderer.move({path: m[0] for path, m in motion.transforms.items()})
    return renderer


def measure(renderer: FrameRenderer, reference: np.ndarray) -> tuple[float, float]:
    """Mean relative RMSE over the seeds, and seconds a frame (compiled first)."""
    renderer.render(0)
    errors, seconds = [], 0.0
    for seed in SEEDS:
        began = time.perf_counter()
        pixels = renderer.render(seed)[..., :3].astype(np.float64)
        seconds += time.perf_counter() - began
        errors.append(float(np.sqrt(np.mean((pixels - reference) ** 2)) / reference.mean()))
    return float(np.mean(errors)), seconds / len(SEEDS)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--reference-spp", type=int, default=8192)
    parser.add_argument("--scenes", default="knot,globe")
    parser.add_argument("--pixel-filter", default="box", choices=("box", "gaussian"))
    args = parser.parse_args()
    print(f"machine: {machine()}")
    work = Path(tempfile.mkdtemp(prefix="bench-samplers-"))
    size = {"width": args.size, "height": args.size, "pixel_filter": args.pixel_filter}
    for scene in args.scenes.split(","):
        usd = write_animation(
            turntable_animation(frames=8), resolve_scene(scene), work / scene / "a.usda"
        ).path
        stage = Usd.Stage.Open(str(usd))
        truth = placed(stage, RenderOptions(**size, spp=args.reference_spp)).render(99)
        reference = truth[..., :3].astype(np.float64)
        print(f"{scene}: frame {FRAME} at {args.size}², {args.reference_spp}-spp reference")
        print(
            f"  {'spp':>4s} {'sampler':>12s} {'rel. RMSE':>9s} {'s/frame':>7s} {'efficiency':>10s}"
        )
        for spp in COUNTS:
            results = {
                sampler: measure(
                    placed(stage, RenderOptions(**size, spp=spp, sampler=sampler)), reference
                )
                for sampler in SAMPLERS
            }
            base_error, base_seconds = results["multijitter"]
            for sampler, (error, seconds) in results.items():
                efficiency = base_error**2 * base_seconds / (error**2 * seconds)
                print(f"  {spp:4d} {sampler:>12s} {error:9.4f} {seconds:7.3f} {efficiency:9.2f}×")


if __name__ == "__main__":
    main()
