"""The frame loop against what it stands on: Dr.Jit's frozen functions, and pure ray casting.

For a turntable of ``knot`` at each size, in one run:

  (1) the frame loop as the service runs it (``FrameRenderer``: move the model, ``mi.render``
      with an opaque seed), the baseline;
  (2) the same loop with ``mi.render`` inside ``@dr.freeze``, which records the kernels once
      and replays them without tracing the integrator again (and whether its frames are
      the same: the largest difference of a pixel, relative to the frame's mean);
  (3) a pure Mitsuba ray-casting kernel on the same scene: every camera sample's primary ray
      through ``scene.ray_intersect``, and nothing else (no shading, no bounce, no film).

Reports milliseconds a frame (median after two warm-up frames), camera samples a second per
core for (1) and rays a second per core for (3): the limit the renderer stands against.
Run: ``make bench`` or ``python -m benchmarks.bench_frameloop [--frames N]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Usd

from benchmarks.machine import machine
from service.motion import turntable_animation
from service.render import FrameRenderer, RenderOptions
from service.usd import read_animation, resolve_scene, write_animation
from service.usd.reader import StageAnimation

CASES = [(64, 1), (128, 16), (256, 64)]  # size², spp


def median_ms(frame: Callable[[int], Any], frames: int) -> float:
    times = []
    for i in range(frames):
        began = time.perf_counter()
        frame(i)
        times.append(time.perf_counter() - began)
    return statistics.median(times[2:]) * 1e3


def ray_casting(renderer: FrameRenderer, spp: int) -> Callable[[int], Any]:
    """One frame's primary rays, ``spp`` a pixel, intersected and evaluated."""
    import drjit as dr

    mi, scene = renderer.mi, renderer.translation.scene
    sensor = scene.sensors()[0]
    width, height = (int(v) for v in sensor.film().crop_size())
    sampler = mi.load_dict({"type": "independent"})

    def frame(seed: int) -> Any:
        count = width * height * spp
        sampler.seed(dr.opaque(mi.UInt32, seed), count)
        pixel = dr.arange(mi.UInt32, count) // spp
        position = mi.Vector2f(mi.Float(pixel % width), mi.Float(pixel // width))
        position += sampler.next_2d()
        ray, _ = sensor.sample_ray(
            0.0, 0.5, position / mi.ScalarVector2f(width, height), mi.Point2f(0.5)
        )
        hit = scene.ray_intersect(ray)
        dr.eval(hit.t)
        dr.sync_thread()  # kernels launch asynchronously: wait for this one to end
        return hit.t

    return frame


def measure(
    stage: Usd.Stage, animation: StageAnimation, size: int, spp: int, frames: int
) -> tuple[float, float, float, float]:
    """Milliseconds a frame of (1), (2) and (3), and how far (2)'s frames are from (1)'s."""
    import drjit as dr

    renderer = FrameRenderer(stage, RenderOptions(width=size, height=size, spp=spp))
    mi, scene = renderer.mi, renderer.translation.scene
    plain: list[np.ndarray] = []
    frozen: list[np.ndarray] = []

    @dr.freeze
    def frozen_render(scene: Any, seed: Any) -> Any:
        return mi.render(scene, spp=spp, seed=seed)

    def loop(i: int) -> None:
        renderer.move({p: m[i] for p, m in animation.transforms.items()})
        plain.append(np.asarray(renderer.render(i)))

    def frozen_loop(i: int) -> None:
        renderer.move({p: m[i] for p, m in animation.transforms.items()})
        frozen.append(np.asarray(frozen_render(scene, dr.opaque(mi.UInt32, i))))

    loop_ms = median_ms(loop, frames)
    frozen_ms = median_ms(frozen_loop, frames)
    difference = max(
        float(np.abs(a[..., :3] - b[..., :3]).max() / max(a[..., :3].mean(), 1e-9))
        for a, b in zip(plain, frozen, strict=True)
    )
    return loop_ms, frozen_ms, difference, median_ms(ray_casting(renderer, spp), frames)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=12)
    args = parser.parse_args()
    print(f"machine: {machine()}")
    cores = os.cpu_count() or 1
    work = Path(tempfile.mkdtemp(prefix="bench-frameloop-"))
    usd = write_animation(
        turntable_animation(frames=args.frames), resolve_scene("knot"), work / "animation.usda"
    ).path
    stage = Usd.Stage.Open(str(usd))
    animation = read_animation(stage)
    print(f"knot turntable, {args.frames} frames, medians after two warm-up frames")
    print(f"{'':>12} {'(1) loop':>10} {'(2) frozen':>16} {'max Δ/mean':>11} {'(1) samples/s/core':>19} "
          f"{'(3) rays/s/core':>16} {'(3)/(1)':>8}")  # fmt: skip
    for size, spp in CASES:
        loop_ms, frozen_ms, difference, cast_ms = measure(stage, animation, size, spp, args.frames)
        samples = size * size * spp
        per_core_loop = samples / (loop_ms / 1e3) / cores
        per_core_rays = samples / (cast_ms / 1e3) / cores
        print(
            f"{size:>4}² {spp:>3} spp {loop_ms:8.1f} ms {frozen_ms:8.1f} ms ({loop_ms / frozen_ms:.2f}×)"
            f" {difference:11.1e} {per_core_loop / 1e6:15.2f} M {per_core_rays / 1e6:13.2f} M"
            f" {per_core_rays / per_core_loop:7.1f}×"
        )


if __name__ == "__main__":
    main()
