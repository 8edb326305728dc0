"""Drag → orientations → reduced keyframes → frames, for a long recorded-looking drag.

Times, in one run and on the same drag:
  pipeline   service.motion: vectorised arcball, keyframe reduction, frames at fps
  loop       (a) the same work one Python step per sample (benchmarks/baseline.py)
  scipy      (b) scipy's bare Slerp over the same sample count, evaluated at the frames

and prints the ratios. Run: ``make bench`` or ``python -m benchmarks.bench_rotation``.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from benchmarks import baseline
from service.motion import animation_from_drag, parse_drag_path

FPS = 24.0
TOLERANCE_DEG = 0.05


def recorded_drag(samples: int, rate_hz: float = 1000.0, seed: int = 7) -> dict[str, Any]:
    """One long free stroke: smooth wandering hand motion at a gaming mouse's rate, 0.1 px steps."""
    rng = np.random.default_rng(seed)
    t = np.arange(samples) / rate_hz
    x = 400 + sum(
        a * np.sin(f * t + p)
        for a, f, p in zip(
            rng.uniform(30, 110, 3), rng.uniform(0.2, 1.5, 3), rng.uniform(0, 6, 3), strict=True
        )
    )
    y = 300 + sum(
        a * np.sin(f * t + p)
        for a, f, p in zip(
            rng.uniform(30, 90, 3), rng.uniform(0.2, 1.5, 3), rng.uniform(0, 6, 3), strict=True
        )
    )
    samples_xyz = np.column_stack([np.round(t, 4), np.round(x, 1), np.round(y, 1)])
    return {
        "viewport": {"width": 800, "height": 600},
        "strokes": [{"samples": samples_xyz.tolist()}],
    }


def best_of(repeat: int, work: Callable[[], object]) -> float:
    timings = []
    for _ in range(repeat):
        start = time.perf_counter()
        work()
        timings.append(time.perf_counter() - start)
    return min(timings)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    drag = parse_drag_path(recorded_drag(args.samples))
    stroke = drag.strokes[0].samples

    def pipeline() -> object:
        animation = animation_from_drag(drag, fps=FPS, tolerance_deg=TOLERANCE_DEG)
        return animation.frame_orientations, animation

    def loop() -> tuple[list[int], list[baseline.Quat]]:
        qs = baseline.stroke_orientations(
            stroke, (400.0, 300.0), 300.0, "shoemake", (1.0, 0.0, 0.0, 0.0)
        )
        times = [s[0] for s in stroke]
        keys = baseline.greedy_reduction(times, qs, math.radians(TOLERANCE_DEG))
        return keys, baseline.sample_frames([times[k] for k in keys], [qs[k] for k in keys], FPS)

    frames, animation = pipeline()
    times = animation.samples.times
    rotations = Rotation.from_quat(animation.samples.orientations, scalar_first=True)
    frame_times = animation.frame_times

    def scipy_slerp() -> object:
        return Slerp(times, rotations)(frame_times)

    t_pipeline = best_of(args.repeat, pipeline)
    t_scipy = best_of(args.repeat, scipy_slerp)
    start = time.perf_counter()
    loop_keys, loop_frames_list = loop()
    t_loop = time.perf_counter() - start
    loop_frames = np.array(loop_frames_list)
    agreement = np.degrees(
        2 * np.arccos(np.clip(np.abs(np.sum(loop_frames * frames, axis=1)), 0, 1))
    ).max()

    print(
        f"drag: {args.samples} samples, {animation.duration:.1f} s, {len(frame_times)} frames at {FPS:g} fps"
    )
    print(
        f"keyframes: {len(animation.key_times)} (max error {math.degrees(animation.max_error):.4f}° ≤ {TOLERANCE_DEG}°)"
    )
    print(f"loop (greedy) keyframes: {len(loop_keys)}; frames agree within {agreement:.4f}°")
    print(f"{'pipeline':<10} {t_pipeline * 1e3:9.1f} ms")
    print(
        f"{'loop (a)':<10} {t_loop * 1e3:9.1f} ms   pipeline is {t_loop / t_pipeline:6.1f}x faster (target >= 20x)"
    )
    print(
        f"{'scipy (b)':<10} {t_scipy * 1e3:9.1f} ms   pipeline takes {t_pipeline / t_scipy:6.2f}x its time (target <= 3x)"
    )


if __name__ == "__main__":
    main()
