"""Noise targets over a turntable: does every frame reach the error it was asked for?

For the knot and the globe, an 8-frame turntable at ``--size``²: each frame's reference is a
``--reference-spp`` frame with the same integrator and sampler (what the frames converge to,
the clamp included: its bias is bench_fireflies' to measure), rendered as two independent
halves whose difference estimates its own error, which is taken out of each frame's (errors
that are independent add in quadrature; at 4 096 spp the knot's is about 0.006, a third of
the smallest target). Each frame is then rendered to targets of 0.1, 0.05 and 0.02, plain
and with ``denoise`` (the target then holds for the denoised frame), and the run reports the
samples frames took, their estimates, their true relative RMS error against the reference,
the worst frame's error over the target, and the seconds per frame.
Run: ``make bench`` or ``python -m benchmarks.bench_noise``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from pxr import Usd

from benchmarks.machine import machine
from service.motion import turntable_animation
from service.render import FrameRenderer, RenderOptions
from service.render.layers import denoised_rgb
from service.render.noise import relative_noise
from service.usd import read_animation, resolve_scene, write_animation

TARGETS = (0.1, 0.05, 0.02)
FRAMES = 8


def placed(stage: Usd.Stage, options: RenderOptions) -> Iterator[tuple[int, FrameRenderer]]:
    """A renderer with each of the turntable's frames placed in turn."""
    start = stage.GetStartTimeCode()
    motion = read_animation(stage, [start + i for i in range(FRAMES)])
    renderer = FrameRenderer(stage, options)
    for index in range(FRAMES):
        renderer.move({path: m[index] for path, m in motion.transforms.items()})
        yield index, renderer


def frames(
    stage: Usd.Stage, options: RenderOptions
) -> list[tuple[np.ndarray, int, float | None, float]]:
    """Each frame's RGB (denoised when asked), samples, estimate and seconds."""
    out = []
    for index, renderer in placed(stage, options):
        began = time.perf_counter()
        frame = renderer.render_frame(index)
        pixels = denoised_rgb(frame.pixels, options) if options.denoise else frame.pixels
        spent = time.perf_counter() - began
        out.append((pixels[..., :3].astype(np.float64), frame.spp, frame.noise, spent))
    return out


def references(stage: Usd.Stage, options: RenderOptions) -> list[tuple[np.ndarray, float]]:
    """Each frame's reference, as two independent halves averaged, and its own relative
    RMS error, estimated from them."""
    out = []
    for index, renderer in placed(stage, options):
        a, b = (renderer.render(seed)[..., :3].astype(np.float64) for seed in (index, 1000 + index))
        out.append(((a + b) / 2, relative_noise(a, b)))
    return out


def true_error(pixels: np.ndarray, truth: np.ndarray, truth_error: float) -> float:
    """The relative RMS error of ``pixels``, the reference's own taken out: independent
    errors add in quadrature."""
    mean = float(truth.mean())
    squared = float(np.mean((pixels - truth) ** 2)) - (truth_error * mean) ** 2
    return float(np.sqrt(max(squared, 0.0))) / mean


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--reference-spp", type=int, default=4096)
    parser.add_argument("--scenes", default="knot,globe")
    parser.add_argument("--targets", default=",".join(map(str, TARGETS)))
    args = parser.parse_args()
    print(f"machine: {machine()}")
    work = Path(tempfile.mkdtemp(prefix="bench-noise-"))
    size = {"width": args.size, "height": args.size}
    for scene in args.scenes.split(","):
        usd = write_animation(
            turntable_animation(frames=FRAMES), resolve_scene(scene), work / scene / "a.usda"
        ).path
        stage = Usd.Stage.Open(str(usd))

        half = RenderOptions(**size, spp=args.reference_spp // 2, pixel_filter="box")
        truths = references(stage, half)
        own = [e for _, e in truths]
        print(
            f"{scene}: {FRAMES} frames at {args.size}², each against its own reference, whose "
            f"own error ({min(own):.4f}–{max(own):.4f}) is taken out"
        )
        print(
            f"  {'target':>6s} {'denoise':>7s} {'spp':>11s} {'estimate':>13s} "
            f"{'true error':>13s} {'worst/target':>12s} {'s/frame':>7s}"
        )
        for target in (float(t) for t in args.targets.split(",")):
            for denoise in (False, True):
                options = RenderOptions(**size, spp=8192, noise=target, denoise=denoise)
                rendered = frames(stage, options)
                spp = [s for _, s, _, _ in rendered]
                estimates = [e or 0.0 for _, _, e, _ in rendered]
                errors = [
                    true_error(pixels, truth, truth_error)
                    for (pixels, *_), (truth, truth_error) in zip(rendered, truths, strict=True)
                ]
                worst = max(errors, key=lambda e: abs(e / target - 1.0))
                seconds = float(np.mean([t for *_, t in rendered[1:]]))
                print(
                    f"  {target:6.2f} {'yes' if denoise else 'no':>7s} "
                    f"{min(spp):5d}–{max(spp):<5d} {min(estimates):.4f}–{max(estimates):.4f} "
                    f"{min(errors):.4f}–{max(errors):.4f} {worst / target:12.2f} {seconds:7.2f}"
                )


if __name__ == "__main__":
    main()
