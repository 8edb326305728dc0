"""A moving mesh as an instance or moved vertex by vertex: which makes a turntable's frames
cheaper?

An instance moves by its transform, so a frame builds only the scene's top-level
acceleration structure again; but every ray that enters it is transformed into it and
traverses a second tree. Moved vertices put the mesh in the scene's one tree, at the cost of
building it again every frame. For each shipped scene and for procedural scans of
``--triangles`` (alone under the sun and sky a user's model is given, no floor), a
turntable's frames at ``--size``² for each of
``--spp``, both ways in the same run, their frames taken in turn (move, then render) so that
the machine's drift falls on both alike. Prints the median seconds of a frame past the first
``--frames``, the instance's over the vertices' (above 1: the vertices win), and which way
``VERTEX_MOVES_PER_SAMPLE`` chooses.
Run: ``make bench`` or ``python -m benchmarks.bench_moving``.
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
from service.render import FrameRenderer, RenderOptions, translate
from service.usd import read_animation
from tests.scans import write_scan

WAYS = {"instance": 0.0, "vertices": float("inf")}


def renderer_moving_by(stage: Usd.Stage, options: RenderOptions, ratio: float) -> FrameRenderer:
    """A renderer whose moving meshes move as ``VERTEX_MOVES_PER_SAMPLE = ratio`` says."""
    chosen = translate.VERTEX_MOVES_PER_SAMPLE
    translate.VERTEX_MOVES_PER_SAMPLE = ratio
    try:
        return FrameRenderer(stage, options)
    finally:
        translate.VERTEX_MOVES_PER_SAMPLE = chosen


def frame_seconds(stage: Usd.Stage, options: RenderOptions, frames: int) -> dict[str, float]:
    """Median seconds of a frame past the first, each way, the ways' frames interleaved."""
    animation = read_animation(stage)
    renderers = {way: renderer_moving_by(stage, options, r) for way, r in WAYS.items()}
    seconds: dict[str, list[float]] = {way: [] for way in WAYS}
    for index, code in enumerate(animation.time_codes[:frames]):
        for way, renderer in renderers.items():
            began = time.perf_counter()
            renderer.move({p: m[index] for p, m in animation.transforms.items()}, code)
            renderer.render(index)
            seconds[way].append(time.perf_counter() - began)
    return {way: float(np.median(spent[1:])) for way, spent in seconds.items()}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scenes", default="knot,globe,die,gnomon,boulder")
    parser.add_argument("--triangles", default="2e4,2e5,1e6")
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--spp", default="4,64")
    parser.add_argument("--frames", type=int, default=5)
    args = parser.parse_args()
    print(f"machine: {machine()}")
    print(f"VERTEX_MOVES_PER_SAMPLE = {translate.VERTEX_MOVES_PER_SAMPLE}")
    work = Path(tempfile.mkdtemp(prefix="bench-moving-"))
    stages = {scene: turntable_stage(scene, work) for scene in args.scenes.split(",") if scene}
    for triangles in (int(float(t)) for t in args.triangles.split(",") if t):
        scan = work / f"scan-{triangles}.usdc"
        write_scan(triangles, scan)
        stages[f"scan of {triangles:,}"] = turntable_stage(str(scan), work)
    print(f"seconds a frame at {args.size}², median of frames 2-{args.frames}")
    print(f"  {'scene':>18s} {'spp':>4s} {'instance':>8s} {'vertices':>8s} {'ratio':>6s} chosen")
    for name, stage in stages.items():
        for spp in (int(s) for s in args.spp.split(",")):
            options = RenderOptions(width=args.size, height=args.size, spp=spp)
            seconds = frame_seconds(stage, options, args.frames)
            chosen = FrameRenderer(stage, options).translation.moving
            way = "vertices" if all(m.points is not None for m in chosen) else "instance"
            ratio = seconds["instance"] / seconds["vertices"]
            print(
                f"  {name:>18s} {spp:4d} {seconds['instance']:8.3f} {seconds['vertices']:8.3f} "
                f"{ratio:5.2f}× {way}"
            )


if __name__ == "__main__":
    main()
