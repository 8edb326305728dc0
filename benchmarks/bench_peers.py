"""Blender Cycles against arcball-render on the same USD file, in one run.

Writes a knot turntable (8 frames) with the project, then renders it with Blender Cycles on
the CPU (``benchmarks/peer_blender.py``, run by the ``bpy`` wheel's own Python) and with
arcball-render, both on ``--threads`` threads with the same resolution, camera, bounce depth,
indirect clamp and pixel filter's blur, no denoiser and no adaptive sampling, and reports:
  - seconds per frame at equal samples (``--size``², ``--spp``; frames 1–7, as frame 0
    builds what later frames reuse);
  - seconds per frame at equal quality: each renderer renders frame 0 at ``--quality-size``²
    with 4 … 512 spp and once with ``--reference-spp`` (its own reference); the error a frame
    has is its RMS difference from that reference over the reference's mean, and the time
    each renderer needs to reach the error arcball-render's ``--spp`` frame has is read off
    its curve (interpolated on log–log axes, or extrapolated as 1/√spp past its last point),
    and the same for arcball-render with ``--sampler orthogonal``;
  - seconds for the whole process to write 8 frames, start-up included: the
    ``arcball-render render`` command against Blender's process, at equal samples, and with
    ours at the samples that leave the error Cycles' ``--spp`` frame has (read off the
    equal-quality curves);
  - both denoised (OIDN, albedo and normal guides on both sides; both through a box filter of
    one pixel, held to box-filtered references), to the error each side's denoised ``--spp``
    frame has.
Equal error means equal pictures only where both are as sharp, so Cycles' pixel filter is
set to our default's blur (``CYCLES_FILTER``).
Blender's USD import converts UsdLux intensities by its own factors (a sun's strength is 4×
the USD intensity, a sphere light's watts are a third of what its USD radiance needs, a
distant light's angle doubles) and gives point lights a soft falloff; the plan sets each
light back to the USD's values, and the run prints both renderers' mean brightness.
Run: ``make bench-peers`` or ``python -m benchmarks.bench_peers --blender-python PYTHON``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import OpenImageIO as oiio
from pxr import Usd, UsdLux

from benchmarks.machine import machine
from service.motion import turntable_animation
from service.render import FrameRenderer, RenderOptions, samples_taken
from service.render.layers import denoised_rgb
from service.render.options import CLAMP_INDIRECT
from service.usd import resolve_scene, write_animation

ROOT = Path(__file__).parents[1]
#: What starts each of peer_blender.py's lines among Blender's own.
PREFIX = "arcball-peer"
LADDER = (4, 8, 16, 32, 64, 128, 256, 512)
MAX_DEPTH = 6
#: Cycles' pixel filter, of our default's blur. Cycles triples a Gaussian's width before
#: it evaluates exp(-2 (6v / width)²) (``filter_table`` in its ``film.cpp``), so σ is a
#: quarter of the width: 2 px is σ 0.5, the blur of our tent (σ 0.51). Its default, a
#: Blackman-Harris of 1.5 px (doubled to 3 px), has σ 0.42: a slightly sharper picture.
CYCLES_FILTER = ("GAUSSIAN", 2.0)
#: Denoised, ours renders through a box filter of one pixel (OIDN wants uncorrelated pixels):
#: so does Cycles.
CYCLES_DENOISED_FILTER = ("BOX", 1.0)


def light_plan(stage: Usd.Stage) -> tuple[dict[str, dict[str, Any]], list[float]]:
    """Blender light settings that emit what the USD's lights do (as arcball-render reads
    them: ``service/render/translate.py``), and the dome's colour for the world."""
    lights: dict[str, dict[str, Any]] = {}
    world = [0.0, 0.0, 0.0]
    for prim in stage.Traverse():
        if not prim.HasAPI(UsdLux.LightAPI):
            continue
        light = UsdLux.LightAPI(prim)
        power = float(light.GetIntensityAttr().Get() or 0.0) * 2.0 ** float(
            light.GetExposureAttr().Get() or 0.0
        )
        if prim.IsA(UsdLux.DistantLight):  # irradiance in W/m², a delta light
            lights[prim.GetName()] = {"energy": power, "angle": 0.0}
        elif prim.IsA(UsdLux.SphereLight):
            # Cycles' sphere light of P watts and radius r has radiance P / (4π² r²).
            radius = float(UsdLux.SphereLight(prim).GetRadiusAttr().Get())
            watts = power * 4.0 * math.pi**2 * radius**2
            lights[prim.GetName()] = {
                "energy": watts,
                "shadow_soft_size": radius,
                "use_soft_falloff": False,
            }
        elif prim.IsA(UsdLux.DomeLight):
            color = light.GetColorAttr().Get() or (1.0, 1.0, 1.0)
            world = [power * float(c) for c in color]
    return lights, world


def blender(python: str, plan: dict[str, Any]) -> tuple[list[dict[str, Any]], float]:
    """Run a plan in Blender's Python: each frame's line, and the process's seconds."""
    began = time.perf_counter()
    done = subprocess.run(
        [python, str(ROOT / "benchmarks" / "peer_blender.py")],
        input=json.dumps(plan),
        capture_output=True,
        text=True,
        check=False,
    )
    seconds = time.perf_counter() - began
    if done.returncode != 0:
        sys.exit(f"Blender failed:\n{done.stderr[-3000:]}")
    lines = [
        json.loads(line.removeprefix(PREFIX))
        for line in done.stdout.splitlines()
        if line.startswith(PREFIX)
    ]
    return lines, seconds


def read_rgb(path: Path) -> np.ndarray:
    pixels = oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)
    return np.asarray(pixels, dtype=np.float64)[..., :3]


def relative_error(frame: np.ndarray, reference: np.ndarray) -> float:
    return float(np.sqrt(np.mean((frame - reference) ** 2)) / reference.mean())


def seconds_to_reach(
    curve: list[tuple[int, float, float]], target: float, column: int = 1
) -> float:
    """The seconds at which a curve of (spp, seconds, error) reaches ``target`` error; with
    ``column`` 0, the samples."""
    for r0, r1 in itertools.pairwise(curve):
        (v0, e0), (v1, e1) = (r0[column], r0[2]), (r1[column], r1[2])
        if e1 <= target <= e0:
            u = (math.log(e0) - math.log(target)) / (math.log(e0) - math.log(e1))
            return math.exp(math.log(v0) + u * (math.log(v1) - math.log(v0)))
    last = curve[-1] if target < curve[-1][2] else curve[0]
    return last[column] * (last[2] / target) ** 2  # error ∝ 1/√spp, time ∝ spp


def ours(
    stage: Usd.Stage,
    size: int,
    spp: int,
    seed: int,
    sampler: str = "multijitter",
    denoise: bool = False,
    pixel_filter: str = RenderOptions.pixel_filter,
) -> tuple[np.ndarray, float]:
    """A frame of arcball-render in this process (compiled first) and its seconds, OIDN's
    included when ``denoise`` (which renders through a box filter)."""
    options = RenderOptions(
        width=size,
        height=size,
        spp=spp,
        sampler=sampler,
        denoise=denoise,
        pixel_filter=pixel_filter,
    )
    renderer = FrameRenderer(stage, options)
    renderer.render(seed)
    began = time.perf_counter()
    pixels = renderer.render(seed + 1)
    rgb = denoised_rgb(pixels, options) if denoise else pixels[..., :3]
    return rgb.astype(np.float64), time.perf_counter() - began


Curve = list[tuple[int, float, float]]


def cycles_curve(
    python: str,
    plan: dict[str, Any],
    ladder: list[dict[str, Any]],
    work: Path,
    reference: np.ndarray,
    denoise: bool,
) -> Curve:
    """Cycles' (spp, seconds, error) along ``ladder``, against ``reference``; denoised, through
    ``CYCLES_DENOISED_FILTER``."""
    tag = "d" if denoise else "q"
    settings = {"denoise": True, "pixel_filter": CYCLES_DENOISED_FILTER} if denoise else {}
    renders = [{**r, **settings, "folder": str(work / f"{tag}{r['spp']}")} for r in ladder]
    lines, _ = blender(python, {**plan, "renders": renders})
    seconds = {Path(line["folder"]).name: line["seconds"] for line in lines}
    return [
        (
            r["spp"],
            seconds[f"{tag}{r['spp']}"],
            relative_error(read_rgb(work / f"{tag}{r['spp']}" / "frame.0000.exr"), reference),
        )
        for r in ladder
    ]


def our_curve(
    stage: Usd.Stage, size: int, reference: np.ndarray, counts: list[int], **settings: Any
) -> Curve:
    curve = []
    for spp in counts:
        pixels, spent = ours(stage, size, spp, 1, **settings)
        curve.append((spp, spent, relative_error(pixels, reference)))
    return curve


def our_process(usd: Path, output: Path, size: int, spp: int) -> float:
    """Seconds for the ``arcball-render render`` command to write every frame of ``usd``."""
    began = time.perf_counter()
    command = [str(Path(sys.executable).parent / "arcball-render"), "render", str(usd)]
    command += ["-o", str(output), "--width", str(size), "--height", str(size)]
    command += ["--spp", str(spp), "--max-depth", str(MAX_DEPTH)]
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - began


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--blender-python", default=str(ROOT / ".venv-peers" / "bin" / "python"))
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--quality-size", type=int, default=128)
    parser.add_argument("--reference-spp", type=int, default=4096)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-peers-"))
    usd = write_animation(
        turntable_animation(frames=8), resolve_scene("knot"), work / "knot" / "animation.usda"
    ).path
    stage = Usd.Stage.Open(str(usd))
    lights, world = light_plan(stage)
    plan = {"usd": str(usd), "lights": lights, "world": world, "threads": args.threads}
    render = {
        "max_depth": MAX_DEPTH,
        "seed": 0,
        "clamp_indirect": CLAMP_INDIRECT,
        "pixel_filter": CYCLES_FILTER,
    }

    # Whole processes, 8 frames each; Blender's lines also give its seconds per frame.
    our_process_s = our_process(usd, work / "ours", args.size, args.spp)
    frames = {**render, "size": args.size, "spp": args.spp, "frames": list(range(8))}
    lines, their_process = blender(
        args.blender_python, {**plan, "renders": [{**frames, "folder": str(work / "cycles")}]}
    )
    their_frame = float(np.mean([line["seconds"] for line in lines[1:]]))
    our_frame = float(np.mean([ours(stage, args.size, args.spp, seed)[1] for seed in range(1, 4)]))

    # Equal quality: each against its own reference, frame 0.
    q = args.quality_size
    ladder = [{**render, "size": q, "spp": spp, "frames": [0]} for spp in LADDER]
    reference = {**render, "size": q, "spp": args.reference_spp, "seed": 99, "frames": [0]}
    references = {"reference": CYCLES_FILTER, "box-reference": CYCLES_DENOISED_FILTER}
    renders = [
        {**reference, "pixel_filter": f, "folder": str(work / name)}
        for name, f in references.items()
    ]
    blender(args.blender_python, {**plan, "renders": renders})
    cycles_reference, cycles_box_reference = (
        read_rgb(work / name / "frame.0000.exr") for name in references
    )
    cycles = cycles_curve(args.blender_python, plan, ladder, work, cycles_reference, False)
    our_reference, _ = ours(stage, q, args.reference_spp, 99)
    our = our_curve(stage, q, our_reference, list(LADDER))
    target = next(e for spp, _, e in our if spp == args.spp)
    their_time, our_time = (seconds_to_reach(c, target) for c in (cycles, our))
    # The orthogonal sampler, to the same error: its counts are what it takes (p², p prime).
    counts = sorted({samples_taken(spp, "orthogonal") for spp in LADDER})
    orthogonal = our_curve(stage, q, our_reference, counts, sampler="orthogonal")
    orthogonal_time = seconds_to_reach(orthogonal, target)
    # The whole process at equal error: ours at the samples that leave Cycles' --spp error
    # at the quality size, assumed to leave it at --size too (both fall as 1/√spp).
    their_error = next(e for spp, _, e in cycles if spp == args.spp)
    matched_spp = math.ceil(seconds_to_reach(our, their_error, column=0))
    matched_process = our_process(usd, work / "matched", args.size, matched_spp)
    # Both denoised (OIDN with albedo and normal guides on both sides), to the error each
    # side's own denoised --spp frame leaves, each against its own box-filtered reference.
    cycles_denoised = cycles_curve(
        args.blender_python, plan, ladder, work, cycles_box_reference, True
    )
    # OIDN takes frames through a box filter: so is the reference they are held to.
    box_reference, _ = ours(stage, q, args.reference_spp, 99, pixel_filter="box")
    our_denoised = our_curve(stage, q, box_reference, list(LADDER), denoise=True)
    denoised_rows = []
    for side, curve in (("ours", our_denoised), ("Cycles'", cycles_denoised)):
        aim = next(e for spp, _, e in curve if spp == args.spp)
        denoised_rows.append(
            (
                f"s/frame to {aim:.3f}, {side} denoised {args.spp} spp",
                seconds_to_reach(cycles_denoised, aim),
                seconds_to_reach(our_denoised, aim),
            )
        )

    print(f"machine: {machine()}")
    print(
        f"knot turntable, {args.threads} threads, max depth {MAX_DEPTH}, "
        f"indirect clamp {CLAMP_INDIRECT:g}"
    )
    print(
        f"  mean brightness at {q}², Cycles / arcball-render references: "
        f"{cycles_reference.mean() / our_reference.mean():.3f}"
    )
    print(f"  Cycles' pixel filter: {CYCLES_FILTER[0].lower()}, {CYCLES_FILTER[1]:g} px")
    print(f"  {'':44s} {'Cycles':>8s} {'arcball':>8s} {'ratio':>7s}")
    rows = [
        (f"s/frame at {args.spp} spp, {args.size}²", their_frame, our_frame),
        (f"s/frame to {target:.3f} relative error, {q}²", their_time, our_time),
        ("  the same, --sampler orthogonal", their_time, orthogonal_time),
        *denoised_rows,
        (f"whole process, 8 frames at {args.spp} spp, {args.size}²", their_process, our_process_s),
        (
            f"  the same, ours at {matched_spp} spp (error {their_error:.3f})",
            their_process,
            matched_process,
        ),
    ]
    for name, theirs, own in rows:
        print(f"  {name:44s} {theirs:8.2f} {own:8.2f} {theirs / own:6.1f}×")
    print(f"  error by spp at {q}² (Cycles / arcball-render):")
    for (spp, _, theirs), (_, _, own) in zip(cycles, our, strict=True):
        print(f"    {spp:4d}  {theirs:.4f} / {own:.4f}")
    print("  orthogonal: " + ", ".join(f"{spp} spp {e:.4f}" for spp, _, e in orthogonal))
    print(f"  denoised, error by spp at {q}² (Cycles / arcball-render):")
    for (spp, _, theirs), (_, _, own) in zip(cycles_denoised, our_denoised, strict=True):
        print(f"    {spp:4d}  {theirs:.4f} / {own:.4f}")


if __name__ == "__main__":
    main()
