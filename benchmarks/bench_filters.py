"""Pixel filters at equal samples: which leaves the least noise for the time, at what blur?

For the knot and the globe, frames 0, 2 and 5 of a turntable at ``--size``² and ``--spp``,
three seeds each, against a ``--reference-spp`` reference per frame through the same filter
(the default sampler). Printed for each of ``PIXEL_FILTERS``: relative RMSE, seconds a frame
at ``--size``² and at ``--time-size``² (the filters' frames interleaved, median of
``--repeats``), the efficiency against ``gaussian`` (its ``error² × seconds`` over the
filter's, at ``--time-size``: above 1, the filter reaches an error sooner), and how far the
filter's reference lies from the Gaussian's (relative RMS): the blur each one adds.
Run: ``make bench`` or ``python -m benchmarks.bench_filters``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.bench_samplers import FRAMES, measure, place, relative_rmse
from benchmarks.machine import machine
from benchmarks.stages import turntable_stage
from service.render import FrameRenderer, RenderOptions
from service.render.options import PIXEL_FILTERS


def interleaved_seconds(renderers: dict[str, FrameRenderer], repeats: int) -> dict[str, float]:
    """Median seconds a frame for each renderer, compiled first, their frames taken in turn
    so that the machine's drift falls on all alike."""
    for renderer in renderers.values():
        renderer.render(0)
    seconds: dict[str, list[float]] = {name: [] for name in renderers}
    for seed in range(1, repeats + 1):
        for name, renderer in renderers.items():
            began = time.perf_counter()
            renderer.render(seed)
            seconds[name].append(time.perf_counter() - began)
    return {name: float(np.median(spent)) for name, spent in seconds.items()}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--time-size", type=int, default=256)
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--reference-spp", type=int, default=2048)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--scenes", default="knot,globe")
    args = parser.parse_args()
    print(f"machine: {machine()}")
    work = Path(tempfile.mkdtemp(prefix="bench-filters-"))
    for scene in args.scenes.split(","):
        stage = turntable_stage(scene, work)
        size = {"width": args.size, "height": args.size}
        results, references = {}, {}
        for name in PIXEL_FILTERS:
            truth = FrameRenderer(
                stage, RenderOptions(**size, spp=args.reference_spp, pixel_filter=name)
            )
            references[name] = {}
            for frame in FRAMES:
                place(truth, stage, frame)
                references[name][frame] = truth.render(99)[..., :3].astype(np.float64)
            renderer = FrameRenderer(stage, RenderOptions(**size, spp=args.spp, pixel_filter=name))
            results[name] = measure(renderer, stage, references[name])
        timed = {
            name: FrameRenderer(
                stage,
                RenderOptions(
                    width=args.time_size, height=args.time_size, spp=args.spp, pixel_filter=name
                ),
            )
            for name in PIXEL_FILTERS
        }
        seconds = interleaved_seconds(timed, args.repeats)
        print(
            f"{scene}: frames {FRAMES} at {args.size}², {args.spp} spp, "
            f"{args.reference_spp}-spp references; seconds also at {args.time_size}²"
        )
        print(
            f"  {'filter':>8s} {'rel. RMSE':>9s} {'s/frame':>7s} {f's at {args.time_size}²':>9s} "
            f"{'efficiency':>10s} {'ref. from gaussian':>18s}"
        )
        base_error = results["gaussian"][0]
        for name, (error, small_seconds, _) in results.items():
            efficiency = base_error**2 * seconds["gaussian"] / (error**2 * seconds[name])
            blur = np.mean(
                [relative_rmse(references[name][f], references["gaussian"][f]) for f in FRAMES]
            )
            print(
                f"  {name:>8s} {error:9.4f} {small_seconds:7.3f} {seconds[name]:9.3f} "
                f"{efficiency:9.2f}× {blur:18.4f}"
            )


if __name__ == "__main__":
    main()
