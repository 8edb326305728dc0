"""The web page's preview: how long a frame takes to draw, simplified mesh against full mesh.

Starts the service on a free 127.0.0.1 port and opens the page in Debian's headless Chromium
(``$CHROMIUM``, default ``/usr/bin/chromium``). For each shipped scene it draws 120 frames (best of three rounds) of a
turning model on an 800 × 600 canvas from the preview mesh (``GET
/v1/scenes/{name}/preview-mesh``, 4 000 triangles by default) and, as the baseline in the same
run, from the full mesh (``max_triangles=50000``), and times the route itself.
Run: ``make bench`` or ``python -m benchmarks.bench_web``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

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


if __name__ == "__main__":
    main()
