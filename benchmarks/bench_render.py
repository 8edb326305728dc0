"""A turntable of ``knot`` rendered three ways, side by side in one run, plus quality per time.

  (1) the CLI end to end: ``arcball-render render`` in a fresh process (USD read → EXR written)
  (2) pure ``mi.render`` of the same frames, the scene prebuilt (the floor for (1))
  (3) a naive loop: the scene translated and loaded anew per frame, EXR written synchronously

then RMSE against a high-spp reference of low spp + OIDN against plain spp, and the peak
memory of one 512² frame. Run: ``make bench`` or ``python -m benchmarks.bench_render``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from pxr import Usd

from benchmarks.machine import machine
from service.motion import turntable_animation
from service.render import FrameRenderer, RenderOptions, render_animation, translate_stage
from service.render.layers import exr_pixels
from service.render.output import write_exr
from service.usd import read_animation, resolve_scene, write_animation


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=48)
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--low-spp", type=int, default=16, help="spp of the denoised image")
    parser.add_argument("--reference-spp", type=int, default=1024)
    args = parser.parse_args()
    print(f"machine: {machine()}")
    work = Path(tempfile.mkdtemp(prefix="bench-render-"))
    usd = write_animation(
        turntable_animation(frames=args.frames), resolve_scene("knot"), work / "animation.usda"
    ).path
    stage = Usd.Stage.Open(str(usd))
    options = RenderOptions(width=args.size, height=args.size, spp=args.spp)
    n = args.frames

    start = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "service",
            "render",
            str(usd),
            "-o",
            str(work / "cli"),
            "--width",
            str(args.size),
            "--height",
            str(args.size),
            "--spp",
            str(args.spp),
        ],
        check=True,
        capture_output=True,
    )
    t_cli = time.perf_counter() - start

    renderer = FrameRenderer(stage, options)
    animation = read_animation(stage)
    renderer.render(0)  # compile once, as (1) does on its first frame
    t_pure = t_move = 0.0
    for i in range(n):
        began = time.perf_counter()
        renderer.move({p: m[i] for p, m in animation.transforms.items()})
        t_move += time.perf_counter() - began
        began = time.perf_counter()
        renderer.render(i)
        t_pure += time.perf_counter() - began

    import mitsuba as mi

    (work / "naive").mkdir()
    start = time.perf_counter()
    for i in range(n):
        translation = translate_stage(stage, options, float(i))
        pixels = np.asarray(mi.render(translation.scene, spp=args.spp, seed=i), dtype=np.float32)
        write_exr(
            work / "naive" / f"{i}.exr",
            exr_pixels(pixels, options, None, translation.camera.to_world),
            options.channel_names(),
            {},
        )
    t_naive = time.perf_counter() - start

    print(
        f"knot turntable: {n} frames, {args.size}², {args.spp} spp, variant {renderer.variant}, {renderer.translation.triangles} triangles"
    )
    print(
        f"(2) pure mi.render     {t_pure:7.1f} s  {n / t_pure:5.2f} frames/s   (+ {t_move / n * 1e3:.0f} ms a frame moving the meshes)"
    )
    print(
        f"(1) CLI end to end     {t_cli:7.1f} s  {n / t_cli:5.2f} frames/s   {t_pure / t_cli:.2f}x the throughput of (2) (target >= 0.9)"
    )
    print(
        f"(3) naive loop         {t_naive:7.1f} s  {n / t_naive:5.2f} frames/s   (1) is {t_naive / t_cli:.2f}x faster (target > 1)"
    )

    frames = [0, n // 4, n // 2]  # the first one compiles: its time is left out
    timings, errors = {}, {}
    # All three through a box filter, which denoising needs, so that only the noise differs.
    reference = render_animation(
        stage,
        work / "ref",
        RenderOptions(
            width=args.size, height=args.size, spp=args.reference_spp, pixel_filter="box"
        ),
        frames,
    )
    ref = [read(f.path) for f in reference.frames]
    for label, opts in (
        (
            f"{args.spp} spp",
            RenderOptions(width=args.size, height=args.size, spp=args.spp, pixel_filter="box"),
        ),
        (
            f"{args.low_spp} spp + OIDN",
            RenderOptions(width=args.size, height=args.size, spp=args.low_spp, denoise=True),
        ),
    ):
        result = render_animation(stage, work / label.replace(" ", ""), opts, frames)
        timings[label] = np.mean([f.render_seconds for f in result.frames[1:]])
        errors[label] = np.mean(
            [rmse(read(f.path), r) for f, r in zip(result.frames, ref, strict=True)]
        )
    for label in timings:
        print(
            f"quality: {label:<18} {timings[label]:.2f} s a frame, RMSE {errors[label]:.4f} against {args.reference_spp} spp"
        )

    probe = (
        "import resource; from pxr import Usd; from pathlib import Path; "
        "from service.render import RenderOptions, render_animation; "
        f"render_animation(Usd.Stage.Open({str(usd)!r}), Path({str(work / 'mem')!r}), RenderOptions(width=512, height=512, spp={args.spp}), [0]); "
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    )
    peak_kib = int(
        subprocess.run(
            [sys.executable, "-c", probe], check=True, capture_output=True, text=True
        ).stdout.split()[-1]
    )
    print(f"peak memory of a process rendering one 512² frame: {peak_kib / 1024:.0f} MiB")


def read(path: Path) -> np.ndarray:
    import OpenImageIO as oiio

    image = oiio.ImageInput.open(str(path))
    try:
        return np.asarray(image.read_image(format=oiio.FLOAT))[..., :3]
    finally:
        image.close()


if __name__ == "__main__":
    main()
