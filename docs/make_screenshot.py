"""Take ``docs/web-page.png``: the web page mid-drag, through Debian's headless Chromium.

Start a service first (``make run``), then, from the repository root:
``.venv/bin/python -m docs.make_screenshot [URL]`` (default ``http://127.0.0.1:8000``).
"""

from __future__ import annotations

import sys
from pathlib import Path

from playwright.sync_api import sync_playwright

from tests.helpers import launch_chromium

OUTPUT = Path(__file__).with_name("web-page.png")


def main(url: str) -> None:
    with sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        page = browser.new_page(viewport={"width": 1200, "height": 720})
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
        page.screenshot(path=str(OUTPUT))
        page.mouse.up()
        page.keyboard.up("Control")
        browser.close()
    print(f"wrote {OUTPUT}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "http://127.0.0.1:8000")
