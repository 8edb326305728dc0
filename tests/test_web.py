"""The web page in a real headless Chromium against a real server: drags, recording, rendering.

Playwright drives Debian's ``chromium`` (``$CHROMIUM``, default ``/usr/bin/chromium``; ``make
test`` installs it). Every check reads what a person would see or download, plus the page's
``data-orientation``, which the service's own math must reproduce from the downloaded drag path.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import OpenImageIO as oiio
import pytest
from playwright.sync_api import Browser, Page, sync_playwright

from service.motion import parse_drag_path, sample_orientations
from service.rotation import (
    angle_between,
    axis_angle_from_quaternion,
    quaternion_conjugate,
    quaternion_multiply,
)

from .helpers import Server, drop_file, launch_chromium, make_token, wait_for
from .modelfiles import write_glb


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    running = Server(tmp_path_factory.mktemp("web") / "data", "--workers", "1").start()
    yield running
    running.stop()


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as playwright:
        launched = launch_chromium(playwright)
        yield launched
        launched.close()


@pytest.fixture
def page(browser: Browser, server: Server) -> Iterator[Page]:
    opened = browser.new_page(viewport={"width": 1200, "height": 800}, accept_downloads=True)
    problems: list[str] = []
    opened.on("pageerror", lambda error: problems.append(f"page error: {error}"))
    # Console errors fail the test, except the browser's note of an HTTP error status, which
    # the page answers itself (and the error test provokes on purpose).
    opened.on(
        "console",
        lambda m: (
            problems.append(f"console: {m.text}")
            if m.type == "error" and "Failed to load resource" not in m.text
            else None
        ),
    )
    opened.goto(server.url + "/")
    opened.wait_for_selector("#view[data-scene='gnomon']")
    yield opened
    opened.close()
    assert not problems, problems


def canvas_size(page: Page) -> tuple[float, float]:
    """The drawing surface in CSS pixels: the canvas inside its border."""
    width, height = page.locator("#view").evaluate("v => [v.clientWidth, v.clientHeight]")
    return float(width), float(height)


def drag(
    page: Page, path: list[tuple[float, float]], pause_ms: float = 0, hold_ms: float = 0
) -> list[tuple[float, float]]:
    """Press at the first point (pixels from the canvas's centre), move through the rest, hold
    still for ``hold_ms``, release.

    Returns the points in the canvas's own pixels (from its top-left), as the page records them.
    """
    box = page.locator("#view").bounding_box()
    assert box is not None
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx + path[0][0], cy + path[0][1])
    page.mouse.down()
    for dx, dy in path[1:]:
        if pause_ms:
            page.wait_for_timeout(pause_ms)
        page.mouse.move(cx + dx, cy + dy)
    if hold_ms:
        page.wait_for_timeout(hold_ms)
    page.mouse.up()
    width, height = canvas_size(page)
    return [(width / 2 + dx, height / 2 + dy) for dx, dy in path]


def line(start: tuple[float, float], end: tuple[float, float], steps: int = 12) -> list:
    return [tuple(np.array(start) + (np.array(end) - start) * i / steps) for i in range(steps + 1)]


def orientation(page: Page) -> np.ndarray:
    """The orientation the preview shows, once the page has drawn what it was last told."""
    page.evaluate(
        "() => new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))"
    )
    return np.array(json.loads(page.locator("#view").get_attribute("data-orientation") or "null"))


def downloaded_drag(page: Page) -> dict[str, Any]:
    with page.expect_download() as info:
        page.click("#download")
    return json.loads(Path(info.value.path()).read_text())


def canvas_pixels(page: Page, path: Path) -> np.ndarray:
    page.locator("#view").screenshot(path=str(path))
    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT))


def test_page_and_its_files_are_served(server: Server, page: Page) -> None:
    assert httpx.get(server.url + "/").headers["content-type"].startswith("text/html")
    script = httpx.get(server.url + "/web/app.js")
    assert script.status_code == 200 and "javascript" in script.headers["content-type"]
    assert httpx.get(server.url + "/web/nothing.js").status_code == 404
    # The page's own files only: not its dev tools.
    for tooling in ("node_modules/eslint/package.json", "package.json", "eslint.config.js"):
        assert httpx.get(f"{server.url}/web/{tooling}").status_code == 404, tooling
    scenes = page.locator("#shipped option").all_text_contents()
    assert sorted(scenes) == ["boulder", "die", "globe", "gnomon", "knot"]
    assert np.allclose(orientation(page), [1, 0, 0, 0])
    assert page.locator("#render").is_disabled()  # nothing recorded yet


def test_a_drag_is_recorded_as_moved_and_turns_the_preview_as_the_service_will(
    server: Server, page: Page, tmp_path: Path
) -> None:
    before = canvas_pixels(page, tmp_path / "before.png")
    moves = drag(page, line((-120, 40), (60, -50)))
    after = canvas_pixels(page, tmp_path / "after.png")
    assert np.mean(np.abs(after - before)) > 0.01  # the preview turned

    recorded = downloaded_drag(page)
    width, height = canvas_size(page)
    assert recorded["viewport"] == pytest.approx({"width": width, "height": height})
    assert recorded["ball"]["center"] == pytest.approx([width / 2, height / 2])
    assert recorded["ball"]["radius"] == pytest.approx(min(width, height) / 2)
    assert recorded["mode"] == "shoemake" and len(recorded["strokes"]) == 1
    camera = httpx.get(server.url + "/v1/scenes/gnomon/preview-mesh").json()["camera"]
    assert recorded["view_orientation"] == pytest.approx(camera["orientation"])
    samples = np.array(recorded["strokes"][0]["samples"])
    # The press, every move, and the release where the last move left the pointer.
    assert samples[:, 1:] == pytest.approx(np.array([*moves, moves[-1]]), abs=0.01)
    assert samples[0, 0] == 0.0 and np.all(np.diff(samples[:, 0]) >= 0.0)

    # The service's math, fed the downloaded file, ends where the page's preview did.
    motion = sample_orientations(parse_drag_path(recorded))
    assert angle_between(motion.orientations[-1], orientation(page)) < 1e-9
    assert np.degrees(angle_between(motion.orientations[-1], [1, 0, 0, 0])) > 10
    assert httpx.post(server.url + "/v1/keyframes", json=recorded).status_code == 200

    page.click("#replay")  # replay runs the motion again and ends where the drag ended
    page.wait_for_function("document.querySelector('#replay').textContent === 'Replay'")
    assert angle_between(motion.orientations[-1], orientation(page)) < 1e-6
    page.click("#clear")
    assert page.locator("#recording-summary").text_content() == "Nothing recorded yet."
    assert np.allclose(orientation(page), [1, 0, 0, 0])


def view_rotation(recorded: dict[str, Any], stroke: int) -> np.ndarray:
    """The rotation one stroke made, in the camera's view space."""
    drag_path = parse_drag_path(recorded)
    motion = sample_orientations(drag_path)
    times = [s[0] for s in recorded["strokes"][stroke]["samples"]]
    start, end = (np.argmin(np.abs(motion.times - t)) for t in (times[0], times[-1]))
    world = quaternion_multiply(
        motion.orientations[end], quaternion_conjugate(motion.orientations[start])
    )
    c = np.array(recorded["view_orientation"])
    return quaternion_multiply(quaternion_multiply(quaternion_conjugate(c), world), c)


def test_shift_constrains_the_drag_to_the_nearest_view_axis(page: Page) -> None:
    path = line((40, 150), (160, 110))  # below the centre: nearest the vertical arc (view x)
    drag(page, path)
    page.keyboard.down("Shift")
    drag(page, path)
    page.keyboard.up("Shift")
    recorded = downloaded_drag(page)
    assert [s["constraint"] for s in recorded["strokes"]] == [None, "nearest-view"]
    free_axis, free_angle = axis_angle_from_quaternion(view_rotation(recorded, 0))
    axis, angle = axis_angle_from_quaternion(view_rotation(recorded, 1))
    assert np.degrees(angle) > 1 and np.degrees(free_angle) > 5
    assert abs(axis[0]) == pytest.approx(1.0, abs=1e-9)  # about the view's x axis alone
    assert abs(free_axis[0]) < 0.99  # the same moves unconstrained turn about another axis


def test_the_ball_follows_the_canvas_when_it_resizes(page: Page) -> None:
    drag(page, line((-50, 0), (50, 20)))
    first = canvas_size(page)
    page.set_viewport_size({"width": 900, "height": 700})
    page.wait_for_function(f"document.querySelector('#view').width !== {round(first[0])}")
    width, height = canvas_size(page)
    assert width < first[0]
    moves = drag(page, line((-60, -30), (80, 10)))
    recorded = downloaded_drag(page)
    ball = recorded["ball"]
    assert ball["radius"] == pytest.approx(min(first) / 2)
    # Recorded in the first canvas's pixels, at the same place on the ball as on the new one.
    radius = min(width, height) / 2
    expected = [((x - width / 2) / radius, (height / 2 - y) / radius) for x, y in moves]
    samples = np.array(recorded["strokes"][1]["samples"])[:-1, 1:]
    on_ball = np.column_stack(
        [
            (samples[:, 0] - ball["center"][0]) / ball["radius"],
            (ball["center"][1] - samples[:, 1]) / ball["radius"],
        ]
    )
    assert on_ball == pytest.approx(np.array(expected), abs=1e-4)


def test_spin_keeps_turning_after_a_flick(page: Page) -> None:
    page.check("#spin")
    drag(page, line((-150, 0), (150, 0), steps=6))
    first = orientation(page)
    page.wait_for_timeout(200)
    assert angle_between(first, orientation(page)) > 1e-3
    recorded = downloaded_drag(page)
    assert recorded["strokes"][0]["spin"] == {"deceleration_deg_s2": 720}


def test_choosing_a_preset_shows_its_settings(page: Page) -> None:
    assert page.input_value("#preset") == "preview"
    assert page.input_value("#spp") == "48" and not page.is_checked("#denoise")
    page.wait_for_selector("#preset[data-presets='3']", state="attached")
    page.select_option("#preset", "draft")
    page.wait_for_function("document.querySelector('#spp').value === '8'")
    assert page.is_checked("#denoise")
    page.select_option("#preset", "preview")
    page.wait_for_function("document.querySelector('#spp').value === '48'")
    assert not page.is_checked("#denoise")


def test_render_shows_progress_then_the_frames(server: Server, page: Page) -> None:
    page.select_option("#size", "160x120")
    page.fill("#spp", "1")
    page.fill("#fps", "6")
    page.uncheck("#progressive")  # the frames are shown once the job is done
    page.check("#compare")  # and the drag under every mapping, linked with them
    page.evaluate(
        """() => {
            window.statusLog = [];
            new MutationObserver(() => window.statusLog.push(
                document.querySelector('#job-status').textContent)
            ).observe(document.querySelector('#job-status'), {childList: true, subtree: true});
        }"""
    )
    drag(page, line((-100, 20), (100, -20), steps=30), pause_ms=15)  # half a second: 3+ frames
    page.click("#render")
    page.wait_for_selector("#results:not([hidden])", timeout=120_000)
    log = page.evaluate("window.statusLog")
    assert any("queued" in text for text in log)
    assert any("rendered" in text and "frames" in text for text in log), log
    assert log[-1].endswith("done.")
    assert page.locator("#progress").evaluate("p => p.value === p.max && p.max > 0")
    page.wait_for_function("document.querySelector('#flip-image').naturalWidth === 160")
    frames = int(page.locator("#flip-frame").get_attribute("max") or 0) + 1
    assert frames == page.locator("#progress").evaluate("p => p.max") >= 2
    links = page.locator("#links a")
    assert links.count() == 7 and links.nth(6).text_content() == "Every mapping side by side"
    for href in links.evaluate_all("links => links.map(a => a.href)"):
        assert httpx.get(href).status_code == 200, href


def test_drafts_play_before_the_final_frames(page: Page) -> None:
    page.select_option("#size", "160x120")
    page.fill("#spp", "128")  # finals slow enough (a second each) for the drafts to be seen
    page.fill("#fps", "6")
    assert page.is_checked("#progressive")  # the page's default
    drag(page, line((-100, 20), (100, -20), steps=30), pause_ms=15)
    page.click("#render")
    page.wait_for_function(
        "document.querySelector('#flip-image').src.includes('version=draft')", timeout=60_000
    )
    assert "drafted" in page.text_content("#job-status") or "rendered" in page.text_content(
        "#job-status"
    )
    page.wait_for_function(
        "document.querySelector('#job-status').textContent.endsWith('done.')", timeout=120_000
    )
    page.wait_for_function(
        "document.querySelector('#flip-image').src.includes('version=final')", timeout=10_000
    )
    # "done." comes before the page has read the frames and filled in the links.
    page.wait_for_selector("#results:not([hidden])", timeout=10_000)
    assert page.locator("#links a").count() == 6


def test_analyse_shows_the_services_report_on_the_recording(page: Page) -> None:
    assert page.is_disabled("#analyse")
    drag(page, line((-120, 0), (120, 40), steps=20))
    page.click("#analyse")
    page.wait_for_selector("#analysis:not([hidden])", timeout=30_000)
    report = page.frame_locator("#analysis-report")
    assert "Drag analysis" in report.locator("h1").text_content()
    assert report.locator("svg").count() == 3  # the plots, inline
    assert "closed-loop drift" in report.locator("body").text_content()


def test_a_dropped_glb_is_uploaded_previewed_recorded_and_rendered(
    server: Server, page: Page, tmp_path: Path
) -> None:
    glb = write_glb(tmp_path / "my model.glb")
    before = canvas_pixels(page, tmp_path / "before.png")
    drop_file(page, glb, "model/gltf-binary")
    page.wait_for_selector("#view[data-scene^='asset:']", timeout=30_000)
    scene = page.locator("#view").get_attribute("data-scene") or ""
    assert page.locator("#scene").input_value() == scene
    assert page.locator("#uploaded option").all_text_contents() == ["my model.glb"]
    assert "24 triangles" in page.locator("#upload-status").inner_text()
    # The preview shows the green model, not the gnomon.
    after = canvas_pixels(page, tmp_path / "after.png")
    green = (after[..., 1] > after[..., 0] + 0.1) & (after[..., 1] > after[..., 2] + 0.1)
    assert green.mean() > 0.01 and not np.allclose(before, after)
    page.select_option("#size", "160x120")
    page.fill("#spp", "1")
    page.fill("#fps", "6")
    drag(page, line((-80, 10), (80, -10), steps=20), pause_ms=15)
    assert page.locator("#scene").is_disabled() and page.locator("#model-file").is_disabled()
    page.click("#render")
    page.wait_for_selector("#results:not([hidden])", timeout=120_000)
    page.wait_for_function("document.querySelector('#flip-image').naturalWidth === 160")
    job = httpx.get(server.url + "/v1/jobs").json()["items"][0]
    assert job["scene"] == scene
    # The flipbook plays the frames as they come; the job ends once its previews are stored.
    with server.client() as client:
        assert wait_for(client, job["id"], ("succeeded", "failed"))["status"] == "succeeded"
    # A file that is no model is refused in the service's words, and the page goes on.
    page.click("#clear")
    text = tmp_path / "notes.glb"
    text.write_text("just some notes")
    drop_file(page, text, "model/gltf-binary")
    page.wait_for_selector("#error:not([hidden])")
    assert "notes.glb: not a glTF 2.0 binary" in page.locator("#error").inner_text()
    assert page.locator("#view").get_attribute("data-scene") == scene


def test_errors_from_the_service_are_shown_in_words(page: Page) -> None:
    drag(page, line((-80, 0), (80, 0)))
    page.fill("#spp", "0")
    page.click("#render")
    error = page.locator("#error")
    error.wait_for(state="visible")
    assert "Submitting the render" in error.text_content() and "render.spp" in error.text_content()
    assert page.locator("#render").is_enabled()  # nothing was lost: the recording is still there


def test_touch_and_pen_drags_are_recorded_like_the_mouse(browser: Browser, server: Server) -> None:
    context = browser.new_context(viewport={"width": 1200, "height": 800}, has_touch=True)
    page = context.new_page()
    page.goto(server.url + "/")
    page.wait_for_selector("#view[data-scene='gnomon']")
    page.evaluate(
        """() => { window.kinds = [];
        document.querySelector('#view').addEventListener(
            'pointerdown', (e) => window.kinds.push(e.pointerType)); }"""
    )
    box = page.locator("#view").bounding_box()
    assert box is not None
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    cdp = context.new_cdp_session(page)
    finger = [(cx - 40 + 12 * i, cy + 5 * i) for i in range(8)]
    cdp.send(
        "Input.dispatchTouchEvent",
        {"type": "touchStart", "touchPoints": [dict(zip("xy", finger[0], strict=True))]},
    )
    for x, y in finger[1:]:
        cdp.send(
            "Input.dispatchTouchEvent", {"type": "touchMove", "touchPoints": [{"x": x, "y": y}]}
        )
    cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
    pen = [(cx + 30, cy - 60 + 9 * i) for i in range(8)]
    for kind, (x, y) in [
        ("mousePressed", pen[0]),
        *(("mouseMoved", p) for p in pen[1:]),
        ("mouseReleased", pen[-1]),
    ]:
        cdp.send(
            "Input.dispatchMouseEvent",
            {
                "type": kind,
                "x": x,
                "y": y,
                "button": "left",
                "buttons": 0 if kind == "mouseReleased" else 1,
                "clickCount": 1,
                "pointerType": "pen",
            },
        )
    assert page.evaluate("window.kinds") == ["touch", "pen"]
    recorded = downloaded_drag(page)
    left = box["x"] + (box["width"] - canvas_size(page)[0]) / 2
    top = box["y"] + (box["height"] - canvas_size(page)[1]) / 2
    for stroke, points in zip(recorded["strokes"], (finger, pen), strict=True):
        xy = np.array(stroke["samples"])[:, 1:]
        assert xy[: len(points)] == pytest.approx(np.array(points) - [left, top], abs=0.01)
    context.close()


def test_render_still_finishes_when_the_event_stream_is_refused(page: Page) -> None:
    # A proxy that refuses the stream: the browser gives up on it, and the page polls the job.
    page.route("**/events", lambda route: route.fulfill(status=502, body="bad gateway"))
    page.select_option("#size", "160x120")
    page.fill("#spp", "1")
    drag(page, line((-100, 20), (100, -20), steps=20), pause_ms=15)
    page.click("#render")
    page.wait_for_selector("#results:not([hidden])", timeout=120_000)
    assert page.locator("#job-status").text_content().endswith("done.")
    assert page.locator("#error").is_hidden()


def saturated(pixels: np.ndarray) -> np.ndarray:
    """Where an image is coloured: the model, not the grey floor, the sky or the ball's rim."""
    return np.asarray(pixels.max(axis=2) - pixels.min(axis=2) > 0.1)


@pytest.mark.parametrize("scene", ["gnomon", "knot"])
def test_the_preview_frames_the_model_as_the_render_does(
    server: Server, page: Page, tmp_path: Path, scene: str
) -> None:
    page.select_option("#scene", scene)
    page.wait_for_selector(f"#view[data-scene='{scene}']")
    page.select_option("#size", "160x120")
    # Held before the release, longer than a frame: the last frame is then at rest where the
    # page shows it, not up to 1/24 s of turning before.
    drag(page, line((-90, 30), (90, -54)), pause_ms=20, hold_ms=100)
    orientation(page)
    inner = page.locator("#view").evaluate(
        "v => { const r = v.getBoundingClientRect();"
        " return {x: r.x + v.clientLeft, y: r.y + v.clientTop,"
        " width: v.clientWidth, height: v.clientHeight}; }"
    )
    page.screenshot(path=str(tmp_path / "preview.png"), clip=inner)
    preview = oiio.ImageBufAlgo.resize(
        oiio.ImageBufAlgo.channels(oiio.ImageBuf(str(tmp_path / "preview.png")), (0, 1, 2)),
        roi=oiio.ROI(0, 160, 0, 120, 0, 1, 0, 3),
    ).get_pixels(oiio.FLOAT)
    # The same drag rendered by the service; its albedo layer shows the model free of lighting.
    recorded = downloaded_drag(page)
    render = {"width": 160, "height": 120, "spp": 4, "max_depth": 2, "aovs": ["albedo"]}
    with httpx.Client(base_url=server.url, timeout=60) as client:
        job = client.post("/v1/jobs", json={"drag": recorded, "scene": scene, "render": render})
        links = job.json()["links"]
        deadline = time.monotonic() + 120
        while client.get(links["self"]).json()["status"] != "succeeded":
            assert time.monotonic() < deadline, "the render did not finish"
            time.sleep(0.2)
        last = client.get(links["frames"]).json()[-1]["links"]["exr"]
        (tmp_path / "last.exr").write_bytes(client.get(last).content)
    exr = oiio.ImageBuf(str(tmp_path / "last.exr"))
    channels = [exr.spec().channelnames.index(f"albedo.{c}") for c in "RGB"]
    albedo = exr.get_pixels(oiio.FLOAT)[:, :, channels]
    seen, rendered = saturated(preview), saturated(albedo)
    assert rendered.sum() > 500  # the model covers a good part of the frame
    # Same place, same size: centroids within a pixel, bounding boxes within two. (The overlap
    # is the loosest figure: a one-pixel edge is a large share of a thin arrow.)
    assert (seen & rendered).sum() / (seen | rendered).sum() > 0.75
    assert np.linalg.norm(np.argwhere(seen).mean(0) - np.argwhere(rendered).mean(0)) < 1.0
    for corner in (np.min, np.max):
        assert np.abs(corner(np.argwhere(seen), 0) - corner(np.argwhere(rendered), 0)).max() <= 2


def test_with_auth_required_the_page_asks_for_a_token_once(
    browser: Browser, tmp_path: Path
) -> None:
    token = make_token(tmp_path / "data", "painter")
    guarded = Server(tmp_path / "data", "--workers", "1", "--auth", "required").start()
    opened = browser.new_page(viewport={"width": 1200, "height": 800})
    asked: list[str] = []

    def answer(dialog: Any) -> None:
        asked.append(dialog.message)
        dialog.accept(token)

    opened.on("dialog", answer)
    try:
        opened.goto(guarded.url + "/")
        opened.wait_for_selector("#view[data-scene='gnomon']")  # the scenes came after the token
        assert len(asked) == 1 and "token" in asked[0]
        opened.select_option("#size", "160x120")
        opened.fill("#spp", "1")
        drag(opened, line((-100, 20), (100, -20), steps=30), pause_ms=15)
        opened.click("#render")
        opened.wait_for_selector("#results:not([hidden])", timeout=120_000)
        # The frames and the event stream came with the session's cookie.
        opened.wait_for_function("document.querySelector('#flip-image').naturalWidth === 160")
        assert len(asked) == 1
        assert httpx.get(guarded.url + "/v1/jobs").status_code == 401  # no cookie, no token
        cookie = {c["name"]: c["value"] for c in opened.context.cookies()}["arcball_session"]
        # The cookie alone cannot change anything: another site's page could send it.
        forged = httpx.post(
            guarded.url + "/v1/jobs", json={"turntable": {"frames": 1}, "scene": "die"},
            cookies={"arcball_session": cookie},
        )  # fmt: skip
        assert forged.status_code == 401 and "X-Arcball-Session" in forged.json()["detail"]
    finally:
        opened.close()
        guarded.stop()
