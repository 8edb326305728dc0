"""Datasets over a catalogue, measured on this machine: 200 small models generated procedurally,
uploaded with a tag, and one batch that gives each a 24-view dataset at 128².

It prints the uploads' rate; the batch's frames per second; the server's wall time per frame;
and the share of the wall time (times the workers) not spent rendering (the goal: under
10 %), from ``arcball_frame_seconds`` on ``/metrics``. The baseline, measured in the same run:
the same frames rendered by ``render_animation`` in this process, one model at a time, as a
ratio of the service's frames per second.

Run: ``make bench`` or ``python -m benchmarks.bench_catalogue [--models 200 --views 24]``.
"""

from __future__ import annotations

import argparse
import json
import re
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
import trimesh
from pxr import Usd, UsdGeom

from service.motion.orbits import orbit_directions
from service.render import RenderOptions, render_animation
from service.usd import resolve_scene, write_orbit
from tests.helpers import Server, wait_for

SIZE, WORKERS = 128, 2
RENDER = {"width": SIZE, "height": SIZE, "preset": "draft"}


def model(seed: int) -> trimesh.Trimesh:
    """A lumpy, stretched blob: an icosphere pushed out by a few random bumps."""
    rng = np.random.default_rng(seed)
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    directions = rng.normal(size=(4, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    unit = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    bumps = np.exp(5.0 * (unit @ directions.T - 1.0)) @ rng.uniform(0.1, 0.4, 4)
    mesh.vertices = mesh.vertices * (1.0 + bumps)[:, None] * rng.uniform(0.6, 1.4, 3)
    return mesh


def frame_seconds(client: httpx.Client) -> float:
    text = client.get("/metrics").text
    found = re.search(r"^arcball_frame_seconds_sum(?:\{[^}]*\})? ([0-9.e+-]+)$", text, re.M)
    return float(found.group(1)) if found else 0.0


def in_process(folder: Path, models: int, views: int) -> float:
    """Frames per second of ``render_animation`` alone on ``models`` of them (the baseline)."""
    options = RenderOptions(width=SIZE, height=SIZE, spp=8, max_depth=4, denoise=True)
    directions = orbit_directions("fibonacci", views)
    frames, seconds = 0, 0.0
    folder.mkdir(parents=True)
    for seed in range(models):
        obj = folder / f"m{seed}.usda"
        _usd(model(seed), obj)
        usd = write_orbit(directions, resolve_scene(str(obj)), folder / f"o{seed}" / "a.usda").path
        began = time.perf_counter()
        render_animation(Usd.Stage.Open(str(usd)), folder / f"o{seed}" / "frames", options)
        seconds += time.perf_counter() - began
        frames += views
    return frames / seconds


def _usd(mesh: trimesh.Trimesh, target: Path) -> None:
    stage = Usd.Stage.CreateNew(str(target))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    prim = UsdGeom.Mesh.Define(stage, "/Model")
    stage.SetDefaultPrim(prim.GetPrim())
    prim.CreatePointsAttr(mesh.vertices.tolist())
    prim.CreateFaceVertexCountsAttr([3] * len(mesh.faces))
    prim.CreateFaceVertexIndicesAttr(mesh.faces.ravel().tolist())
    stage.GetRootLayer().Save()


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--models", type=int, default=200)
    parser.add_argument("--views", type=int, default=24)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench-catalogue-"))
    # A catalogue is one batch of a job per model: the queue must hold them all.
    limits = root / "limits.json"
    limits.write_text(json.dumps({"max_queued": max(100, args.models)}))
    server = Server(root / "data", "--workers", str(WORKERS), "--limits", str(limits)).start()
    try:
        with httpx.Client(base_url=server.url, timeout=120) as client:
            began = time.perf_counter()
            for seed in range(args.models):
                body = model(seed).export(file_type="ply")
                answer = client.post(
                    "/v1/assets", params={"name": f"blob{seed}.ply", "tags": "catalogue"},
                    content=body, headers={"content-type": "application/octet-stream"},
                )  # fmt: skip
                assert answer.status_code in (200, 201), answer.text
            uploads = time.perf_counter() - began
            print(
                f"{args.models} models uploaded in {uploads:.1f} s ({args.models / uploads:.1f}/s)"
            )
            rendered_before = frame_seconds(client)
            batch = {"assets": {"tags": ["catalogue"]}, "orbit": {"views": args.views},
                     "renders": [RENDER], "dataset": {"format": ["nerfstudio", "colmap"]}}  # fmt: skip
            began = time.perf_counter()
            created = client.post("/v1/batches", json=batch)
            assert created.status_code == 202, created.text
            for job in created.json()["jobs"]:
                done = wait_for(client, job["id"], ("succeeded", "failed"), timeout=7200)
                assert done["status"] == "succeeded", done
            wall = time.perf_counter() - began
            rendering = frame_seconds(client) - rendered_before
            manifest = client.get(f"/v1/batches/{created.json()['id']}/manifest.jsonl").text
            assert len(manifest.splitlines()) == args.models
    finally:
        server.stop()
    frames = args.models * args.views
    print(f"{frames} frames ({args.models} × {args.views} views, {SIZE}², draft) in {wall:.1f} s")
    print(
        f"  {frames / wall:.1f} frames/s; the server's wall time per frame {wall / frames * 1e3:.0f} ms"
    )
    idle = 1 - rendering / (wall * WORKERS)
    print(f"  not rendering: {idle:.1%} of the wall time × {WORKERS} workers (goal < 10 %)")
    baseline = in_process(root / "baseline", min(args.models, 4), args.views)
    print(f"  baseline, render_animation in process: {baseline:.1f} frames/s on one core")
    print(f"  service / baseline = {frames / wall / baseline:.2f} (with {WORKERS} workers)")


if __name__ == "__main__":
    main()
