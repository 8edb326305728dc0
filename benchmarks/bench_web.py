"""The web page: how long a preview frame takes to draw (simplified mesh against full mesh),
and how the jobs list holds up with 200 jobs changing under it.

Starts the service on a free 127.0.0.1 port and opens the page in Debian's headless Chromium
(``$CHROMIUM``, default ``/usr/bin/chromium``). For each shipped scene it draws 120 frames (best of three rounds) of a
turning model on an 800 × 600 canvas from the preview mesh (``GET
/v1/scenes/{name}/preview-mesh``, 4 000 triangles by default) and, as the baseline in the same
run, from the full mesh (``max_triangles=50000``), and times the route itself.

The jobs list: 200 one-frame jobs are queued, the list shows all 200, and for 8 seconds while
the worker renders them (their rows changing as the stream says) the page's frames are timed
(the gaps between animation frames, the long tasks) and its requests counted; the baseline,
in the same run, is the same list measured for 8 seconds once every job has ended.
Run: ``make bench`` or ``python -m benchmarks.bench_web``.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from playwright.sync_api import sync_playwright

from tests.helpers import Server, launch_chromium

FRAMES = 120

# Runs in the page: the page's own modules, drawing on a canvas of its own.
DRAW_TIMES = """async ([scene, budgets, frames]) => {
    const { ScenePreview } = await import("./web/preview.js");
    const { quaternionFromAxisAngle } = await import("./web/arcball.js");
    const canvas = document.createElement("canvas");
    canvas.width = 800;
    canvas.height = 600;
    const previews = [];
    for (const budget of budgets) {
        const response = await fetch(`v1/scenes/${scene}/preview-mesh?max_triangles=${budget}`);
        const mesh = await response.json();
        const preview = new ScenePreview(canvas);
        preview.setMesh(mesh);
        previews.push({ preview, triangles: mesh.triangles, ms: Infinity });
    }
    // Best of three rounds, the meshes taking turns, so neither pays for the JIT's warm-up.
    for (let round = 0; round < 3; round++) {
        for (const entry of previews) {
            const start = performance.now();
            for (let i = 0; i < frames; i++) {
                const q = quaternionFromAxisAngle([0.3, 1, 0.2], (2 * Math.PI * i) / frames);
                entry.preview.draw(q, 800, 600);
            }
            entry.ms = Math.min(entry.ms, (performance.now() - start) / frames);
        }
    }
    return previews.map(({ triangles, ms }) => ({ triangles, ms }));
}"""


# Runs in the page: the gaps between animation frames and the long tasks over `ms`, and how
# many times the rows changed.
RESPONSIVENESS = """async (ms) => {
    const rows = document.querySelector("#jobs-rows");
    let changes = 0;
    new MutationObserver((m) => (changes += m.length)).observe(rows, { subtree: true, childList: true, attributes: true, characterData: true });
    const long = [];
    new PerformanceObserver((list) => long.push(...list.getEntries().map((e) => e.duration))).observe({ type: "longtask" });
    const gaps = [];
    let last = performance.now();
    const end = last + ms;
    await new Promise((done) => {
        const tick = (now) => {
            gaps.push(now - last);
            last = now;
            if (now < end) requestAnimationFrame(tick); else done();
        };
        requestAnimationFrame(tick);
    });
    gaps.sort((a, b) => a - b);
    return { changes, frames: gaps.length, p99: gaps[Math.floor(gaps.length * 0.99)], max: gaps.at(-1),
             long: long.length, longMs: long.reduce((a, b) => a + b, 0) };
}"""
JOBS = 200
WINDOW_MS = 8000


def jobs_list(browser: Any, tmp: Path) -> tuple[dict[str, float], dict[str, float], int]:
    """The list's responsiveness while 200 jobs change, idle, and the event streams it opened."""
    limits = tmp / "limits.json"
    limits.write_text(json.dumps({"max_queued": JOBS + 10}))
    server = Server(tmp / "jobs-data", "--workers", "1", "--limits", str(limits)).start()
    try:
        with httpx.Client(base_url=server.url, timeout=60) as client:
            body = {
                "scene": "die",
                "turntable": {"frames": 1},
                "render": {"width": 16, "height": 12, "spp": 1},
            }
            ids = [client.post("/v1/jobs", json=body).json()["id"] for _ in range(JOBS)]
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            streams: list[str] = []
            page.on("request", lambda r: streams.append(r.url) if "events" in r.url else None)
            page.goto(server.url + "/#/jobs")
            page.select_option("#jobs-per-page", str(JOBS))
            page.wait_for_function(f"document.querySelectorAll('#jobs-rows tr').length === {JOBS}")
            busy = page.evaluate(RESPONSIVENESS, WINDOW_MS)
            while client.get("/v1/jobs", params={"status": "queued", "limit": 1}).json()["total"]:
                time.sleep(1)
            while client.get("/v1/jobs", params={"status": "running", "limit": 1}).json()["total"]:
                time.sleep(0.5)
            page.wait_for_timeout(1500)  # the last changes shown
            idle = page.evaluate(RESPONSIVENESS, WINDOW_MS)
            done = page.locator("#jobs-rows tr[data-status='succeeded']").count()
            assert done == len(ids), f"{done} of {len(ids)} rows show their job done"
            page.close()
    finally:
        server.stop()
    return busy, idle, len(streams)


def route_latency(url: str, scene: str) -> tuple[float, float]:
    """Milliseconds for the first (simplifying) request and the median of later (cached) ones."""
    with httpx.Client(base_url=url, timeout=60) as client:
        start = time.perf_counter()
        client.get(f"/v1/scenes/{scene}/preview-mesh").raise_for_status()
        first = time.perf_counter() - start
        later = []
        for _ in range(20):
            start = time.perf_counter()
            client.get(f"/v1/scenes/{scene}/preview-mesh").raise_for_status()
            later.append(time.perf_counter() - start)
    return first * 1e3, float(np.median(later)) * 1e3


def main() -> None:
    server = Server(Path(tempfile.mkdtemp(prefix="bench-web-")) / "data", "--workers", "1")
    server.start()
    try:
        scenes = [s["name"] for s in httpx.get(server.url + "/v1/scenes").json()]
        latency = {scene: route_latency(server.url, scene) for scene in scenes}
        with sync_playwright() as playwright:
            browser = launch_chromium(playwright)
            page = browser.new_page()
            page.goto(server.url + "/")
            page.wait_for_selector("#view[data-scene]")
            draws = {s: page.evaluate(DRAW_TIMES, [s, [4000, 50000], FRAMES]) for s in scenes}
            server.stop()
            busy, idle, streams = jobs_list(browser, Path(tempfile.mkdtemp(prefix="bench-jobs-")))
            browser.close()
    finally:
        server.stop()
    print(f"preview frame on an 800x600 2D canvas, {FRAMES} frames, headless Chromium (no GPU):")
    print(f"{'scene':8} {'preview':>16} {'full mesh':>18} {'ratio':>7}   route (cold / cached)")
    for scene in scenes:
        simple, full = draws[scene]
        cold, cached = latency[scene]
        print(
            f"{scene:8} {simple['triangles']:5d} tri {simple['ms']:5.1f} ms "
            f"{full['triangles']:6d} tri {full['ms']:5.1f} ms {full['ms'] / simple['ms']:6.2f}x"
            f"   {cold:5.1f} / {cached:4.1f} ms"
        )
    print(
        f"\njobs list of {JOBS} rows, {WINDOW_MS / 1000:g} s each, {streams} event stream(s) opened:"
    )
    print(
        f"{'':22} {'row changes':>11} {'frames':>7} {'p99 gap':>8} {'max gap':>8} {'long tasks':>11}"
    )
    for name, m in (("while the jobs render", busy), ("idle (baseline)", idle)):
        print(
            f"{name:22} {m['changes']:11d} {m['frames']:7d} {m['p99']:6.1f}ms {m['max']:6.1f}ms"
            f" {m['long']:4d} ({m['longMs']:.0f} ms)"
        )
    print(f"p99 frame gap, rendering / idle: {busy['p99'] / idle['p99']:.2f}x")


if __name__ == "__main__":
    main()
