"""Remake the README's screenshots of the web page, through Debian's headless Chromium.

``docs/web-page.png`` is the drag view mid-drag; ``docs/web-jobs.png``, ``docs/web-job.png``,
``docs/web-inspector.png``, ``docs/web-models.png`` and ``docs/web-new.png`` are the control
room's views, showing jobs this script submits (small orbits and turntables, rendered for
real) and a model it uploads.

Start a service without auth first (``make run``), then, from the repository root:
``.venv/bin/python -m docs.make_screenshot [URL]`` (default ``http://127.0.0.1:8000``).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import httpx
from playwright.sync_api import Page, sync_playwright

from tests.helpers import drop_file, launch_chromium
from tests.modelfiles import write_glb

DOCS = Path(__file__).parent


def drag_view(page: Page, url: str) -> None:
    page.goto(url)
    page.wait_for_selector("#view[data-scene]")
    box = page.locator("#view").bounding_box()
    assert box is not None
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx - 140, cy + 60)  # a free stroke first
    page.mouse.down()
    for i in range(1, 16):
        page.mouse.move(cx - 140 + 10 * i, cy + 60 - 6 * i)
    page.mouse.up()
    page.keyboard.down("Control")  # then one about the nearest body axis, caught mid-drag
    page.mouse.move(cx + 90, cy + 110)
    page.mouse.down()
    for i in range(1, 12):
        page.mouse.move(cx + 90 + 9 * i, cy + 110 - 12 * i)
    page.wait_for_timeout(100)
    page.screenshot(path=str(DOCS / "web-page.png"))
    page.mouse.up()
    page.keyboard.up("Control")


def submit_jobs(client: httpx.Client) -> str:
    """A few real jobs to show, one still rendering; the id of a finished orbit with depth."""
    small = {"width": 160, "height": 120, "spp": 8}
    orbit = {"scene": "boulder", "orbit": {"views": 8}, "render": {**small, "aovs": ["depth"]}}
    shown = client.post("/v1/jobs", json=orbit).json()["id"]
    for scene in ("die", "globe", "gnomon"):
        body = {"scene": scene, "turntable": {"frames": 12}, "render": small}
        client.post("/v1/jobs", json=body)
    client.post("/v1/jobs", json={"scene": "knot", "turntable": {"frames": 96}, "render": small})
    while client.get(f"/v1/jobs/{shown}").json()["status"] != "succeeded":
        time.sleep(0.5)
    return shown


def main(url: str) -> None:
    with sync_playwright() as playwright, httpx.Client(base_url=url, timeout=60) as client:
        browser = launch_chromium(playwright)
        page = browser.new_page(viewport={"width": 1200, "height": 720})
        drag_view(page, url)
        shown = submit_jobs(client)
        page.set_viewport_size({"width": 1200, "height": 900})
        page.goto(f"{url}/#/jobs")
        page.wait_for_selector("#jobs-rows tr img.thumb")
        page.wait_for_timeout(1500)
        page.screenshot(path=str(DOCS / "web-jobs.png"))
        page.goto(f"{url}/#/jobs/{shown}")
        page.wait_for_selector("#job-sheet:not([hidden])")
        page.wait_for_timeout(1000)
        page.screenshot(path=str(DOCS / "web-job.png"))
        page.goto(f"{url}/#/jobs/{shown}/frames/2")
        page.wait_for_selector("#viewer-layer option[value='depth']", state="attached")
        page.select_option("#viewer-layer", "depth")
        page.wait_for_selector("#viewer-range:has-text('false colour')")
        box = page.locator("#viewer-canvas").bounding_box()
        assert box is not None
        page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.55)
        page.screenshot(path=str(DOCS / "web-inspector.png"))
        page.goto(f"{url}/#/models")
        with tempfile.TemporaryDirectory() as folder:
            drop_file(page, write_glb(Path(folder) / "L bracket.glb"), "model/gltf-binary", "body")
        row = page.locator("#models-rows tr", has_text="L bracket.glb").first
        row.wait_for(timeout=60_000)
        row.locator("button", has_text="Preview").click()
        page.wait_for_selector("#model-preview[data-asset]")
        page.locator("#model-preview").focus()
        for key in ("ArrowRight", "ArrowRight", "ArrowUp"):
            page.keyboard.press(key)
        page.screenshot(path=str(DOCS / "web-models.png"))
        page.goto(f"{url}/#/new")
        page.wait_for_selector("#render-form[data-ready]")
        page.select_option("#form-kind", "orbit")
        page.select_option("#form-scene", "boulder")
        page.fill("#form-views", "60")
        page.wait_for_selector("#form-cameras[data-cameras='60']")
        page.screenshot(path=str(DOCS / "web-new.png"), full_page=True)
        browser.close()
    print(f"wrote the screenshots in {DOCS}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "http://127.0.0.1:8000")
