"""Fireflies and noise: the default against Mitsuba's unbiased path tracer, and where the tail is.

For the knot and the globe (frame 0 of a turntable, each of ``--sizes``², box filter), renders
a ``--reference-spp`` reference with the unclamped integrator (what ``path`` renders, in
expectation), as two halves of different seeds, then:
  - frames at 16, 64 and 256 spp with ``path`` and independent samples (the baseline: the
    renderer before firefly control), and with the default integrator and sampler: as it
    is, unclamped, and with one light of all sampled at each vertex (as ``path`` does);
  - a frame at each preset (draft, preview, final), against the baseline's 64-spp frame;
  - the tail goal: the default preset's 99.9th-percentile error against ``path``'s 64-spp
    frame's, each the mean over three seeds (one seed's spreads by tens of percent);
  - the tail: for ``path``'s and the default's 64-spp frames, the 0.1 % of pixels with the
    largest error, and the share of their error that each path and light carries (the
    integrator's ``split`` AOVs: direct, indirect or caustic; delta, area or environment);
  - the law: the default frame's RMSE at 16 … 1 024 spp (its mean square over three seeds),
    the reference's own error taken out (the halves' difference measures it), as a multiple
    of what 1/√spp from 16 spp predicts.
Each frame's 99.9th percentile of the per-pixel error (largest channel), its RMSE against the
reference, its mean brightness against the reference's (a clamp's bias), and its seconds.
Run: ``make bench`` or ``python -m benchmarks.bench_fireflies``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Usd

from benchmarks.machine import machine
from benchmarks.stages import turntable_stage
from service.render import FrameRenderer, RenderOptions
from service.render.integrators import SPLIT_PARTS
from service.render.layers import denoised_rgb
from service.render.plugins import integrator_dict
from service.render.presets import DEFAULT_PRESET, PRESETS

VARIANTS: dict[str, dict[str, Any]] = {
    "path, independent": {"integrator": "path", "sampler": "independent"},
    "default, one light of all": {"light_sampling": "uniform"},
    "default, unclamped": {"clamp_indirect": 0.0},
    "default": {},
}
#: The reference: unclamped, so with ``path``'s expected value, but each delta light connected
#: (its error falls faster, and a test holds it to ``path``'s image).
REFERENCE = {"clamp_indirect": 0.0, "sampler": "independent"}
#: ``path`` itself, sample for sample, with the split AOVs.
UNCLAMPED = {**REFERENCE, "light_sampling": "uniform"}
TAIL_VARIANTS = {"64, path": UNCLAMPED, "64, default": {}}
LAW_SPP = (16, 64, 256, 1024)
#: One seed's error is itself noisy where a few paths carry much light: three are averaged.
LAW_SEEDS = (11, 12, 13)
#: The tail goal's frames at three seeds: one seed's p99.9 error of ``path``'s 64-spp frame
#: spreads from 1.07 to 1.82 on the knot at 128² (2026-12-24), so the goal reads their means.
GOAL_SEEDS = (7, 17, 27)
HEADER = f"{'p99.9 error':>11s} {'RMSE':>7s} {'mean/ref':>8s} {'s/frame':>7s}"

#: Renders (pixels, seconds, spp taken) at the given settings and seed.
Render = Callable[..., tuple[np.ndarray, float, int]]


def renderer_of(stage: Usd.Stage, size: int) -> Render:
    def render(
        seed: int = 7, split: bool = False, **settings: Any
    ) -> tuple[np.ndarray, float, int]:
        options = RenderOptions(width=size, height=size, pixel_filter="box", **settings)
        renderer = FrameRenderer(stage, options)
        mi = renderer.mi
        integrator = None
        if split:
            integrator = mi.load_dict({**integrator_dict(mi, options, []), "split": True})
        renderer.render_frame(seed)  # compile first
        began = time.perf_counter()
        if integrator is None:
            frame = renderer.render_frame(seed + 1)
            pixels, spp = frame.pixels, frame.spp
        else:
            scene, spp = renderer.translation.scene, options.samples
            pixels = np.asarray(mi.render(scene, integrator=integrator, spp=spp, seed=seed + 1))
        seconds = time.perf_counter() - began
        if options.denoise:
            pixels = np.concatenate([denoised_rgb(pixels, options), pixels[..., 3:]], axis=-1)
        return pixels.astype(np.float64), seconds, spp

    return render


def rgb(pixels: np.ndarray) -> np.ndarray:
    return pixels[..., :3]


def parts(pixels: np.ndarray) -> np.ndarray:
    """(H, W, parts, 3): the split AOVs, after RGBA."""
    return pixels[..., 4 : 4 + 3 * len(SPLIT_PARTS)].reshape(*pixels.shape[:2], -1, 3)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sizes", default="128,256")
    parser.add_argument("--reference-spp", type=int, default=4096)
    parser.add_argument("--scenes", default="knot,globe")
    parser.add_argument("--law-size", type=int, default=128, help="0 leaves the law out")
    args = parser.parse_args()
    print(f"machine: {machine()}")
    work = Path(tempfile.mkdtemp(prefix="bench-fireflies-"))
    for scene in args.scenes.split(","):
        stage = turntable_stage(scene, work)
        for size in map(int, args.sizes.split(",")):
            scene_at_size(
                f"{scene}, {size}²", renderer_of(stage, size), args, size == args.law_size
            )


def scene_at_size(name: str, render: Render, args: argparse.Namespace, law: bool) -> None:
    halves = [
        render(spp=args.reference_spp // 2, seed=1000 + 10 * i, split=True, **REFERENCE)
        for i in range(2)
    ]
    reference = (halves[0][0] + halves[1][0]) / 2
    # The mean of two halves errs by half their difference: what the law takes out.
    own_error = float(np.mean((rgb(halves[0][0]) - rgb(halves[1][0])) ** 2) / 4)
    seconds = halves[0][1] + halves[1][1]
    print(f"{name}: reference {args.reference_spp} spp unclamped, {seconds:.1f} s")
    against = error_table(render, reference)
    print(f"  {'preset (against 64, path)':28s} {HEADER}")
    for preset, settings in PRESETS.items():
        pixels, seconds, spp = render(**settings)
        report(f"{preset} ({spp} spp)", rgb(pixels), rgb(reference), seconds, against)
    goal_line(render, reference)
    tail_table(render, reference)
    if law:
        law_line(render, reference, own_error)


def error_table(render: Render, reference: np.ndarray) -> tuple[float, float]:
    """Each variant at 16, 64 and 256 spp; returns the baseline's 64-spp p99.9 and seconds."""
    print(f"  {'spp, integrator, sampler':28s} {HEADER}")
    against = (0.0, 0.0)
    for spp in (16, 64, 256):
        baseline = None
        for variant, settings in VARIANTS.items():
            pixels, seconds, _ = render(spp=spp, **settings)
            measured = report(f"{spp}, {variant}", rgb(pixels), rgb(reference), seconds, baseline)
            baseline = baseline or measured
        if spp == 64 and baseline is not None:
            against = baseline
    return against


def goal_line(render: Render, reference: np.ndarray) -> None:
    """The tail goal: the default frame's p99.9 error against ``path``'s 64-spp frame's, each
    the mean over :data:`GOAL_SEEDS`."""
    frames = {
        "path, 64 spp": {"spp": 64, **VARIANTS["path, independent"]},
        f"default ({DEFAULT_PRESET})": PRESETS[DEFAULT_PRESET],
    }
    means = []
    words = []
    for name, settings in frames.items():
        errors = [
            p999(rgb(render(seed=seed, **settings)[0]), rgb(reference)) for seed in GOAL_SEEDS
        ]
        means.append(float(np.mean(errors)))
        words.append(
            f"{name} " + " / ".join(f"{e:.3f}" for e in errors) + f" (mean {means[-1]:.3f})"
        )
    print(
        f"  the tail goal, seeds {GOAL_SEEDS}: "
        + "; ".join(words)
        + f": {means[1] / means[0]:.2f}×"
    )


def p999(pixels: np.ndarray, reference: np.ndarray) -> float:
    """The 99.9th percentile of the per-pixel error (largest channel)."""
    return float(np.percentile(np.abs(pixels - reference).max(axis=-1), 99.9))


def tail_table(render: Render, reference: np.ndarray) -> None:
    print("  the worst 0.1 % of pixels: the share of their error each path and light carries")
    print(f"  {'':22s} " + " ".join(f"{part:>11s}" for part in SPLIT_PARTS))
    for variant, settings in TAIL_VARIANTS.items():
        pixels, _, _ = render(spp=64, split=True, **settings)
        shares = tail_shares(pixels, reference)
        print(f"  {variant:22s} " + " ".join(f"{share:11.1%}" for share in shares))


def law_line(render: Render, reference: np.ndarray, own_error: float) -> None:
    print("  the default's RMSE by spp, as a multiple of 1/√spp from 16 (1.00: the law)")
    errors = []
    for spp in LAW_SPP:
        squares = [
            np.mean((rgb(render(spp=spp, seed=seed)[0]) - rgb(reference)) ** 2)
            for seed in LAW_SEEDS
        ]
        errors.append(np.sqrt(max(float(np.mean(squares)) - own_error, 0.0)))
    words = [
        f"{spp} spp {error:.4f} ({error / (errors[0] * np.sqrt(16 / spp)):.2f})"
        for spp, error in zip(LAW_SPP, errors, strict=True)
    ]
    print("    " + ", ".join(words))


def tail_shares(pixels: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Over the 0.1 % of pixels whose error (largest channel) is largest, each part's share of
    the sum of the parts' absolute errors (mean over channels)."""
    error = np.abs(rgb(pixels) - rgb(reference)).max(axis=-1)
    worst = error >= np.percentile(error, 99.9)
    by_part = np.abs(parts(pixels) - parts(reference)).mean(axis=-1)[worst].sum(axis=0)
    return by_part / by_part.sum()


def report(
    name: str,
    pixels: np.ndarray,
    reference: np.ndarray,
    seconds: float,
    baseline: tuple[float, float] | None,
) -> tuple[float, float]:
    """Print a frame's errors against the reference, and against ``baseline`` (its p99.9
    error and seconds) when given; returns its own."""
    tail = p999(pixels, reference)
    rmse = float(np.sqrt(np.mean((pixels - reference) ** 2)))
    ratio = (
        f"  ({tail / baseline[0]:.2f}× p99.9, {seconds / baseline[1]:.2f}× time)"
        if baseline
        else ""
    )
    print(
        f"  {name:28s} {tail:11.3f} {rmse:7.4f} "
        f"{pixels.mean() / reference.mean():8.4f} {seconds:7.2f}{ratio}"
    )
    return tail, seconds


if __name__ == "__main__":
    main()
