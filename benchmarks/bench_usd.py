"""Write a 10 000-keyframe animation as .usda and .usdc and read it back.

Prints, for each format, the write time, the file size and the time to read every frame's
transform back (``service.usd.read_animation``), next to the time to author the same samples
in memory only (the baseline, measured in the same run).
Run: ``make bench`` or ``python -m benchmarks.bench_usd``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom

from service.motion import Animation
from service.rotation import cumulative_product, quaternion_from_axis_angle
from service.usd import read_animation, resolve_scene, write_animation


def wandering_animation(keys: int, fps: float = 24.0) -> Animation:
    """Keys one frame apart turning about a slowly wandering axis."""
    rng = np.random.default_rng(3)
    t = np.arange(keys) / fps
    axes = np.cumsum(rng.normal(0, 0.05, (keys, 3)), axis=0) + np.array([0.0, 1.0, 0.0])
    q = cumulative_product(quaternion_from_axis_angle(axes, np.full(keys, np.radians(3.0))))
    return Animation(t, q, fps, "slerp", float(t[-1]), 0.0, np.radians(0.05), "benchmark")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--keys", type=int, default=10_000)
    args = parser.parse_args()
    animation = wandering_animation(args.keys)
    scene = resolve_scene("gnomon")

    start = time.perf_counter()
    stage = Usd.Stage.CreateInMemory()
    op = UsdGeom.Xform.Define(stage, "/World/Object").AddOrientOp()
    for code, (w, x, y, z) in enumerate(animation.key_orientations.tolist()):
        op.Set(Gf.Quatf(w, x, y, z), float(code))
    baseline = time.perf_counter() - start
    print(f"{args.keys} keyframes, {len(animation.frame_times)} frames")
    print(f"{'in memory':<8} author {baseline * 1e3:8.1f} ms (baseline)")
    with tempfile.TemporaryDirectory() as folder:
        for suffix in (".usda", ".usdc"):
            path = Path(folder) / f"animation{suffix}"
            start = time.perf_counter()
            write_animation(animation, scene, path)
            written = time.perf_counter() - start
            start = time.perf_counter()
            transforms = read_animation(Usd.Stage.Open(str(path)))
            read = time.perf_counter() - start
            assert len(transforms.time_codes) == len(animation.frame_times)
            size = path.stat().st_size
            print(
                f"{suffix:<8} write {written * 1e3:8.1f} ms ({written / baseline:4.1f}x baseline), "
                f"{size / 1e6:6.2f} MB, read every frame back {read * 1e3:8.1f} ms"
            )


if __name__ == "__main__":
    main()
