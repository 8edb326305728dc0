"""Models of millions of triangles: upload, preview and render a procedural scan.

The scan is a bumpy torus written as a USD crate layer (``.usdc``, about 6 bytes a
triangle), made here at each size asked for. For each it reports, against the same steps on
a scan of 20 000 triangles measured first in the same run:

- ``upload``: ``POST /v1/assets`` to a real server with its default limits, the checks and
  the conversion included (they run in the server's isolated child);
- ``preview``: the first ``GET /v1/assets/{id}/preview-mesh`` once the model is stored;
- ``render``: a one-frame 256² 64-spp turntable of the file by ``arcball-render turntable``
  in a fresh process, its wall time and its peak resident memory (the whole process);
- ``later frame``: each frame past the first of a five-frame turntable in the same way
  (the five frames' wall time less the one frame's, over four);
- ``job``: the same frame as a job of the service, from submission to its frame.

Goals on the 2-core development machine, at 5 million triangles: the upload within the
default limits, the preview within 2 s, the render's peak memory within 4 GiB.
Run: ``make bench`` or ``python -m benchmarks.bench_bigmesh [--triangles 1e6 5e6 1e7]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import httpx

from benchmarks.machine import machine
from tests.helpers import ROOT, Server, submit_and_wait_for_frames
from tests.scans import write_scan

BASELINE_TRIANGLES = 20_000
GOALS = {"preview_s": 2.0, "render_rss_gib": 4.0}


@dataclass
class Steps:
    """One size's figures; a step that was refused holds its answer instead of a time."""

    triangles: int
    file_mb: float
    upload_s: float | str
    preview_s: float | str = "-"
    render_s: float | str = "-"
    render_rss_gib: float | str = "-"
    later_frame_s: float | str = "-"
    job_s: float | str = "-"


def render_in_a_process(
    path: Path, folder: Path, spp: int, size: int, frames: int = 1
) -> tuple[float, float]:
    """Wall seconds and peak resident GiB of ``arcball-render turntable`` on ``path``."""
    command = [
        sys.executable, "-m", "service", "turntable", "--scene", str(path),
        "--frames", str(frames),
        "--width", str(size), "--height", str(size), "--spp", str(spp), "-o", str(folder),
    ]  # fmt: skip
    began = time.perf_counter()
    child = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(child.pid, 0)
    seconds = time.perf_counter() - began
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{' '.join(command)} failed")
    return seconds, usage.ru_maxrss / (1 << 20)  # KiB → GiB


def measure(client: httpx.Client, triangles: int, folder: Path, spp: int, size: int) -> Steps:
    path = folder / f"scan-{triangles}.usdc"
    triangles = write_scan(triangles, path)
    steps = Steps(triangles, path.stat().st_size / 1e6, "-")
    began = time.perf_counter()
    answer = client.post(
        "/v1/assets", content=path.read_bytes(), headers={"Content-Type": "model/vnd.usdc"}
    )
    if answer.status_code not in (200, 201):
        steps.upload_s = f"{answer.status_code}: {answer.json()['detail'][:70]}"
        return steps
    steps.upload_s = time.perf_counter() - began
    asset = answer.json()["id"]
    began = time.perf_counter()
    answer = client.get(f"/v1/assets/{asset}/preview-mesh")
    steps.preview_s = time.perf_counter() - began if answer.is_success else f"{answer.status_code}"
    steps.render_s, steps.render_rss_gib = render_in_a_process(path, folder / "out", spp, size)
    five, _ = render_in_a_process(path, folder / "out5", spp, size, frames=5)
    steps.later_frame_s = (five - steps.render_s) / 4
    body = {
        "scene": f"asset:{asset}",
        "turntable": {"frames": 1},
        "render": {"width": size, "height": size, "spp": spp},
    }
    began = time.perf_counter()
    submit_and_wait_for_frames(client, body, 1, timeout=600)
    steps.job_s = time.perf_counter() - began
    client.delete(f"/v1/assets/{asset}")
    path.unlink()
    return steps


def cell(value: float | str, baseline: float | str, unit: str) -> str:
    if isinstance(value, str):
        return value
    ratio = f" ({value / baseline:.1f}×)" if isinstance(baseline, float) else ""
    return f"{value:.2f} {unit}{ratio}"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--triangles", type=float, nargs="+", default=[1e6, 5e6])
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--size", type=int, default=256)
    args = parser.parse_args()
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        server = Server(folder / "data", "--workers", "1").start()
        try:
            with httpx.Client(base_url=server.url, timeout=600) as client:
                # A first, other model starts the server's checker and its worker's Mitsuba
                # (the baseline's own bytes would find their preview cached).
                measure(client, BASELINE_TRIANGLES // 2, folder, args.spp, args.size)
                rows = [measure(client, BASELINE_TRIANGLES, folder, args.spp, args.size)]
                rows += [
                    measure(client, int(n), folder, args.spp, args.size) for n in args.triangles
                ]
        finally:
            server.stop()
    base = rows[0]
    print(f"{'triangles':>11} {'file':>8} {'upload':>16} {'preview':>16} {'render':>16} "
          f"{'peak RSS':>16} {'later frame':>16} {'job':>16}")  # fmt: skip
    for row in rows:
        print(
            f"{row.triangles:>11,} {row.file_mb:6.1f} MB"
            f" {cell(row.upload_s, base.upload_s, 's'):>16}"
            f" {cell(row.preview_s, base.preview_s, 's'):>16}"
            f" {cell(row.render_s, base.render_s, 's'):>16}"
            f" {cell(row.render_rss_gib, base.render_rss_gib, 'GiB'):>16}"
            f" {cell(row.later_frame_s, base.later_frame_s, 's'):>16}"
            f" {cell(row.job_s, base.job_s, 's'):>16}"
        )
    print(f"goals at 5 million triangles: preview ≤ {GOALS['preview_s']} s, "
          f"render peak RSS ≤ {GOALS['render_rss_gib']} GiB")  # fmt: skip


if __name__ == "__main__":
    main()
