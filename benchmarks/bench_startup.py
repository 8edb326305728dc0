"""How long the command line takes to start: ``--help``, pricing a drag (``keyframes``) and
rendering one frame of 16² at one sample (``render``: start-up, Mitsuba's scene and one
kernel from Dr.Jit's cache, nearly no rendering); and how long ``serve`` takes to answer
``/healthz``.

Each is run as a fresh process, as a person runs it, against two baselines measured in the
same run: Python itself starting (``python -c pass``), and importing every command's module
at once, as the command line did before it imported each when used.
Goals on the 2-core development machine: ``--help`` within 1.0 s, ``keyframes
examples/slow-stroke.json`` within 1.5 s.
``serve`` starts its local cluster in a thread before it imports the application: its time to
the first ``/healthz`` answer is set beside what the two take one after the other, each in a
process of its own in the same run (importing the application; starting and closing a
one-worker cluster).
Run: ``python -m benchmarks.bench_startup [--runs N]``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.machine import machine
from service.motion import turntable_animation
from service.usd import resolve_scene, write_animation
from tests.helpers import Server

ROOT = Path(__file__).parents[1]
EVERY_COMMAND = (
    "import service.cli.analyze, service.cli.animations, service.cli.client, "
    "service.cli.dataset, service.cli.keyframes, service.cli.render, service.cli.serve, "
    "service.cli.tokens, service.cli.usd"
)
CASES = {
    "python -c pass (baseline)": [sys.executable, "-c", "pass"],
    "every command's module (before)": [sys.executable, "-c", EVERY_COMMAND],
    "arcball-render --help": [sys.executable, "-m", "service", "--help"],
    "arcball-render keyframes": [
        sys.executable,
        "-m",
        "service",
        "keyframes",
        "examples/slow-stroke.json",
    ],
}
GOALS = {"arcball-render --help": 1.0, "arcball-render keyframes": 1.5}
#: A one-worker local cluster started and closed, as ``serve`` starts it.
CLUSTER = (
    "from service.api.cluster import start_local_cluster\n"
    "if __name__ == '__main__':\n"
    "    start_local_cluster(1).result().cluster.close()"
)


def seconds(command: list[str], runs: int) -> float:
    """The median wall time of ``runs`` runs (after one to warm the disk cache)."""
    times = []
    for _ in range(runs + 1):
        began = time.perf_counter()
        subprocess.run(command, cwd=ROOT, check=True, capture_output=True)
        times.append(time.perf_counter() - began)
    return statistics.median(times[1:])


def serve_seconds(workers: int, runs: int) -> float:
    """The median time from starting ``serve`` to its first ``/healthz`` answer (polled
    every 0.1 s)."""
    times = []
    for _ in range(runs + 1):
        with tempfile.TemporaryDirectory() as folder:
            server = Server(Path(folder) / "data", "--workers", str(workers))
            began = time.perf_counter()
            server.start()
            times.append(time.perf_counter() - began)
            server.stop()
    return statistics.median(times[1:])


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as folder:
        work = Path(folder)
        usd = write_animation(turntable_animation(frames=2), resolve_scene("knot"), work / "a.usda")
        render = [sys.executable, "-m", "service", "render", str(usd.path), "-o", str(work / "o")]
        render += ["--frames", "0", "--width", "16", "--height", "16", "--spp", "1"]
        cases = {**CASES, "arcball-render render (a 16² frame)": render}
        measured = {name: seconds(command, args.runs) for name, command in cases.items()}
    python, before = (
        measured["python -c pass (baseline)"],
        measured["every command's module (before)"],
    )
    print(f"{'case':34} {'median s':>9} {'× python':>9} {'× before':>9}  goal")
    for name, took in measured.items():
        goal = GOALS.get(name)
        verdict = "" if goal is None else f"≤ {goal:.1f} s: {'met' if took <= goal else 'MISSED'}"
        print(f"{name:34} {took:9.2f} {took / python:9.1f} {took / before:9.2f}  {verdict}")
    importing = seconds([sys.executable, "-c", "import service.api.app"], args.runs)
    cluster = seconds([sys.executable, "-c", CLUSTER], args.runs)
    print(f"importing the application: {importing:.2f} s; a one-worker cluster: {cluster:.2f} s")
    print(f"{'serve to its first /healthz':34} {'median s':>9} {'× both in turn':>15}")
    for workers in (1, 2):
        took = serve_seconds(workers, args.runs)
        print(f"{f'  --workers {workers}':34} {took:9.2f} {took / (importing + cluster):15.2f}")


if __name__ == "__main__":
    main()
