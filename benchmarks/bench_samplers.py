"""Samplers at equal sample counts: which leaves the least noise for the time it takes?

For the knot and the globe, frames 0, 2 and 5 of a turntable at ``--size``²: a
``--reference-spp`` reference for each (multi-jittered, through ``--pixel-filter``, box by
default), then each sampler at 16, 64 and 256 spp (powers of two, which the Sobol samplers
stratify best, and squares, which ``multijitter`` takes as asked; ``orthogonal`` takes the
next square of a prime), three seeds on each frame. Printed: relative RMSE, seconds a frame,
and the efficiency against ``multijitter`` at the same count, ``(error² × seconds)`` of
multijitter over that of the sampler: above 1, the sampler reaches a given error sooner;
and the error of 4 × 4 pixel means over the pixels' own, which white noise leaves at ¼ and
blue noise (error that neighbouring pixels cancel) below it.
Run: ``make bench`` or ``python -m benchmarks.bench_samplers``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from pxr import Usd

from benchmarks.machine import machine
from benchmarks.stages import turntable_stage
from service.render import SAMPLERS, FrameRenderer, RenderOptions, samples_taken
from service.render.options import PIXEL_FILTERS
from service.usd import read_animation

COUNTS = (16, 64, 256)
SEEDS = (1, 2, 3)
FRAMES = (0, 2, 5)
#: The side of the pixel blocks whose mean error tells blue noise from white.
BLOCK = 4


def place(renderer: FrameRenderer, stage: Usd.Stage, frame: int) -> None:
    motion = read_animation(stage, [stage.GetStartTimeCode() + frame])
    renderer.move({path: m[0] for path, m in motion.transforms.items()})


def relative_rmse(frame: np.ndarray, reference: np.ndarray, block: int = 1) -> float:
    """The RMS difference over the reference's mean, of ``block`` × ``block`` pixel means."""
    h, w = (n - n % block for n in frame.shape[:2])

    def means(image: np.ndarray) -> np.ndarray:
        return image[:h, :w].reshape(h // block, block, w // block, block, -1).mean(axis=(1, 3))

    return float(np.sqrt(np.mean((means(frame) - means(reference)) ** 2)) / reference.mean())


def measure(
    renderer: FrameRenderer, stage: Usd.Stage, references: dict[int, np.ndarray]
) -> tuple[float, float, float]:
    """Mean relative RMSE over the frames and seeds, seconds a frame (compiled first), and
    the error of BLOCK × BLOCK pixel means over the pixels' (white noise: 1 / BLOCK)."""
    renderer.render(0)
    errors, blocks, seconds = [], [], 0.0
    for frame, reference in references.items():
        place(renderer, stage, frame)
        for seed in SEEDS:
            began = time.perf_counter()
            pixels = renderer.render(seed)[..., :3].astype(np.float64)
            seconds += time.perf_counter() - began
            errors.append(relative_rmse(pixels, reference))
            blocks.append(relative_rmse(pixels, reference, BLOCK) / errors[-1])
    return float(np.mean(errors)), seconds / len(errors), float(np.mean(blocks))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--reference-spp", type=int, default=4096)
    parser.add_argument("--scenes", default="knot,globe")
    parser.add_argument("--pixel-filter", default="box", choices=tuple(PIXEL_FILTERS))
    args = parser.parse_args()
    print(f"machine: {machine()}")
    work = Path(tempfile.mkdtemp(prefix="bench-samplers-"))
    size = {"width": args.size, "height": args.size, "pixel_filter": args.pixel_filter}
    for scene in args.scenes.split(","):
        stage = turntable_stage(scene, work)
        truth = FrameRenderer(stage, RenderOptions(**size, spp=args.reference_spp))
        references = {}
        for frame in FRAMES:
            place(truth, stage, frame)
            references[frame] = truth.render(99)[..., :3].astype(np.float64)
        print(f"{scene}: frames {FRAMES} at {args.size}², {args.reference_spp}-spp references")
        print(
            f"  {'spp':>4s} {'sampler':>12s} {'taken':>5s} {'rel. RMSE':>9s} {'s/frame':>7s} "
            f"{'efficiency':>10s} {f'{BLOCK}×{BLOCK} blocks':>11s}"
        )
        for spp in COUNTS:
            results = {
                sampler: measure(
                    FrameRenderer(stage, RenderOptions(**size, spp=spp, sampler=sampler)),
                    stage,
                    references,
                )
                for sampler in SAMPLERS
            }
            base_error, base_seconds, _ = results["multijitter"]
            for sampler, (error, seconds, block) in results.items():
                efficiency = base_error**2 * base_seconds / (error**2 * seconds)
                taken = samples_taken(spp, sampler)
                print(
                    f"  {spp:4d} {sampler:>12s} {taken:5d} {error:9.4f} {seconds:7.3f} "
                    f"{efficiency:9.2f}× {block:11.3f}"
                )


if __name__ == "__main__":
    main()
