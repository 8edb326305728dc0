"""The page as the service's control room, in a real headless Chromium against a real server
that really renders: the jobs list and its live bars, one job's page and its actions, the
forms, the models, the EXR viewer, the account, refusals in words, and an axe-core audit.

Alice uses the page (signed in through its account view, as a person would); Bob is the
other user whose jobs she must never see.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import zipfile
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import OpenImageIO as oiio
import pytest
from playwright.sync_api import Browser, BrowserContext, Page, sync_playwright

from service.rotation import angle_between

from .helpers import BIN, Server, as_user, drop_file, launch_chromium, make_token, wait_for
from .modelfiles import write_glb

AXE = Path(__file__).parents[1] / "clients" / "web" / "node_modules" / "axe-core" / "axe.min.js"
SMALL = {"width": 32, "height": 24, "spp": 2}


@pytest.fixture(scope="module")
def tokens(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str | Path]:
    data = tmp_path_factory.mktemp("control-room") / "data"
    return {"data": data, "alice": make_token(data, "alice"), "bob": make_token(data, "bob")}


@pytest.fixture(scope="module")
def server(tokens: dict[str, str | Path]) -> Iterator[Server]:
    running = Server(Path(tokens["data"]), "--workers", "1", "--auth", "required").start()
    yield running
    running.stop()


@pytest.fixture(scope="module")
def alice(server: Server, tokens: dict[str, str | Path]) -> Iterator[httpx.Client]:
    with as_user(server, str(tokens["alice"])) as client:
        yield client


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as playwright:
        launched = launch_chromium(playwright)
        yield launched
        launched.close()


def sign_in(context: BrowserContext, server: Server, token: str) -> None:
    """Sign in through the account view, as a person does."""
    page = context.new_page()
    page.goto(server.url + "/#/account")
    page.fill("#account-token", token)
    page.click("#account-sign-in")
    page.wait_for_selector("#account-who:has-text('Signed in as')")
    page.close()


@pytest.fixture(scope="module")
def context(
    browser: Browser, server: Server, tokens: dict[str, str | Path]
) -> Iterator[BrowserContext]:
    opened = browser.new_context(viewport={"width": 1280, "height": 900}, accept_downloads=True)
    sign_in(opened, server, str(tokens["alice"]))
    yield opened
    opened.close()


@pytest.fixture
def page(context: BrowserContext, server: Server) -> Iterator[Page]:
    opened = context.new_page()
    problems: list[str] = []
    opened.on("pageerror", lambda error: problems.append(f"page error: {error}"))
    # The browser notes each HTTP error status in the console; the page answers those itself.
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


def job_row(page: Page, job_id: str, status: str = "") -> str:
    return f"#jobs-rows tr[data-job='{job_id}']" + (f"[data-status='{status}']" if status else "")


def test_a_job_submitted_with_the_cli_appears_and_its_bar_moves_to_done(
    server: Server, page: Page, tokens: dict[str, str | Path]
) -> None:
    streams: list[str] = []
    page.on("request", lambda r: streams.append(r.url) if "events" in r.url else None)
    page.goto(server.url + "/#/jobs")
    page.wait_for_selector("body[data-live='on']")  # the one stream is open
    command = [str(BIN / "arcball-render"), "submit", "--turntable", "12", "--scene", "die",
               "--server", server.url, "--width", "48", "--height", "36", "--spp", "4"]  # fmt: skip
    env = {**os.environ, "ARCBALL_TOKEN": str(tokens["alice"])}
    made = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
    job_id = json.loads(made.stdout)["id"]
    page.wait_for_selector(job_row(page, job_id), timeout=10_000)
    # From here on the stream moves the row in place: the list is not read again.
    page.locator(job_row(page, job_id)).evaluate("row => row.dataset.watched = 'yes'")
    page.wait_for_selector(
        job_row(page, job_id, "succeeded") + "[data-watched='yes']", timeout=120_000
    )
    bar = page.locator(job_row(page, job_id) + " progress")
    assert bar.evaluate("b => [b.value, b.max]") == [12, 12]
    cells = page.locator(job_row(page, job_id) + " td").all_text_contents()
    assert cells[2:5] == ["turntable", "die", "succeeded"] and cells[6] == "alice"
    page.wait_for_selector(job_row(page, job_id) + " img.thumb")
    # One event stream for the whole list, never one a row.
    assert streams == [server.url + "/v1/events"]


def test_cancel_retry_and_delete_from_the_job_page(
    server: Server, page: Page, alice: httpx.Client
) -> None:
    long = {"scene": "knot", "turntable": {"frames": 400}, "render": {**SMALL, "spp": 16}}
    job_id = alice.post("/v1/jobs", json=long).json()["id"]
    page.goto(f"{server.url}/#/jobs/{job_id}")
    page.wait_for_selector("#job-view:not([hidden])")
    page.fill("#job-priority", "70")
    page.click("#job-set-priority")
    page.wait_for_function("document.querySelector('#job-priority').value === '70'")
    page.click("#job-cancel")
    page.wait_for_selector("#job-view[data-status='canceled']", timeout=60_000)
    assert alice.get(f"/v1/jobs/{job_id}").json()["status"] == "canceled"
    page.click("#job-retry")
    page.wait_for_selector("#job-view[data-status='queued'], #job-view[data-status='running']")
    page.click("#job-cancel")
    page.wait_for_selector("#job-view[data-status='canceled']", timeout=60_000)
    assert "canceled" in page.locator("#job-log").text_content()
    page.click("#job-delete")
    page.wait_for_selector("#jobs-view:not([hidden])")
    assert alice.get(f"/v1/jobs/{job_id}").status_code == 404
    assert page.locator(job_row(page, job_id)).count() == 0


def open_form(page: Page, url: str) -> None:
    page.goto(url + "/#/new")
    page.wait_for_selector("#render-form[data-ready]")


def submit_form(page: Page, kind: str, views: int) -> str:
    open_form(page, page.url.split("#")[0].rstrip("/"))
    page.select_option("#form-kind", kind)
    page.select_option("#form-scene", "gnomon")
    page.select_option("#form-size", "64x48")
    page.fill("#form-spp", "2")
    page.fill("#form-views", str(views))
    page.wait_for_selector(f"#render-form[data-priced='{views}']")  # priced before it is sent
    assert f"{views} frames" in page.locator("#form-price").text_content()
    page.click("#form-submit")
    page.wait_for_url(re.compile(r"#/jobs/[0-9a-f]+$"))
    job_id = page.url.rsplit("/", 1)[1]
    page.wait_for_selector(f"#job-title:has-text('{job_id[:8]}')")
    return job_id


def test_an_orbit_and_a_dataset_from_their_forms_produce_their_files(
    server: Server, page: Page, alice: httpx.Client
) -> None:
    open_form(page, server.url)
    page.select_option("#form-kind", "orbit")
    page.fill("#form-views", "5000")  # refused in words, next to the field; nothing is lost
    page.wait_for_selector("#form-problems li")
    assert "orbit.views" in page.locator("#form-problems").text_content()
    assert page.locator("#form-views").get_attribute("aria-invalid") == "true"
    assert page.locator("#form-views").input_value() == "5000"

    orbit = submit_form(page, "orbit", 3)
    page.wait_for_selector("#job-view[data-status='succeeded']", timeout=120_000)
    assert alice.get(f"/v1/jobs/{orbit}").json()["kind"] == "orbit"
    page.wait_for_selector("#job-links a:has-text('Contact sheet')")

    dataset = submit_form(page, "dataset", 3)
    page.wait_for_selector("#job-view[data-status='succeeded']", timeout=120_000)
    link = page.locator("#job-links a:has-text('Dataset (zip)')")
    link.wait_for()
    with page.expect_download() as info:
        link.click()
    names = zipfile.ZipFile(info.value.path()).namelist()
    assert any(n.endswith("transforms.json") for n in names), names
    assert any("depth/" in n for n in names) and any("masks/" in n for n in names)
    assert alice.get(f"/v1/jobs/{dataset}").json()["frames_total"] == 3


CAMERA_DOTS = """(canvas) => {
    const { data } = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height);
    let dots = 0;
    for (let i = 0; i < data.length; i += 4) {
        if (data[i] > 230 && data[i + 1] > 180 && data[i + 1] < 230 && data[i + 2] < 120) dots++;
    }
    return dots;
}"""


def test_an_orbit_form_draws_its_cameras_around_the_model(server: Server, page: Page) -> None:
    open_form(page, server.url)
    page.select_option("#form-kind", "orbit")
    page.select_option("#form-scene", "gnomon")
    page.fill("#form-views", "3")
    page.wait_for_selector("#form-cameras[data-cameras='3']")
    few = page.locator("#form-cameras").evaluate(CAMERA_DOTS)
    page.fill("#form-views", "40")
    page.wait_for_selector("#form-cameras[data-cameras='40']")
    many = page.locator("#form-cameras").evaluate(CAMERA_DOTS)
    assert few > 0 and many > 4 * few  # a dot per view in front of the camera


def test_an_uploaded_model_is_previewed_turned_and_deleted(
    server: Server, page: Page, alice: httpx.Client, tmp_path: Path
) -> None:
    page.goto(server.url + "/#/models")
    drop_file(page, write_glb(tmp_path / "dropped.glb"), "model/gltf-binary", target="body")
    row = page.locator("#models-rows tr", has_text="dropped.glb")
    row.wait_for(timeout=60_000)
    asset_id = row.get_attribute("data-asset")
    assert "glb" in row.text_content().lower()
    row.locator("button", has_text="Preview").click()
    page.wait_for_selector(f"#model-preview[data-asset='{asset_id}']")
    box = page.locator("#model-preview").bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + box["width"] * 0.3, box["y"] + box["height"] * 0.5)
    page.mouse.down()
    for step in range(1, 11):
        page.mouse.move(
            box["x"] + box["width"] * (0.3 + 0.04 * step), box["y"] + box["height"] * 0.45
        )
    page.mouse.up()
    turned = json.loads(page.locator("#model-preview").get_attribute("data-orientation") or "null")
    assert np.degrees(angle_between(turned, [1, 0, 0, 0])) > 10
    page.locator("#model-preview").focus()
    page.keyboard.press("ArrowUp")  # the keyboard turns it too
    again = json.loads(page.locator("#model-preview").get_attribute("data-orientation") or "null")
    assert np.degrees(angle_between(again, turned)) > 5
    row.locator("button", has_text="Delete").click()
    page.wait_for_selector(f"#models-rows tr[data-asset='{asset_id}']", state="detached")
    assert alice.get(f"/v1/assets/{asset_id}").status_code == 404


def exr_channel(alice: httpx.Client, job_id: str, channel: str) -> np.ndarray:
    data = alice.get(f"/v1/jobs/{job_id}/frames/0.exr").content
    path = Path(f"/tmp/{job_id}.exr")
    path.write_bytes(data)
    try:
        image = oiio.ImageBuf(str(path))
        names = list(image.spec().channelnames)
        return np.asarray(image.get_pixels(oiio.FLOAT))[..., names.index(channel)]
    finally:
        path.unlink()


def test_the_exr_viewer_reads_depth_under_the_cursor_as_the_exr_holds_it(
    server: Server, page: Page, alice: httpx.Client
) -> None:
    body = {
        "scene": "globe",
        "orbit": {"views": 2},
        "render": {**SMALL, "aovs": ["depth", "normal"]},
    }
    job_id = alice.post("/v1/jobs", json=body).json()["id"]
    wait_for(alice, job_id, ("succeeded",))
    depth = exr_channel(alice, job_id, "Z")
    y, x = (int(v) for v in np.argwhere(depth > 0)[len(np.argwhere(depth > 0)) // 2])
    page.goto(f"{server.url}/#/jobs/{job_id}/frames/0")
    page.wait_for_selector("#viewer-layer option[value='depth']", state="attached")
    page.select_option("#viewer-layer", "depth")
    page.wait_for_selector("#viewer-range:has-text('false colour')")
    box = page.locator("#viewer-canvas").bounding_box()
    assert box is not None
    height, width = depth.shape
    page.mouse.move(
        box["x"] + (x + 0.5) * box["width"] / width, box["y"] + (y + 0.5) * box["height"] / height
    )
    text = page.locator("#viewer-pixel").text_content() or ""
    assert f"pixel ({x}, {y})" in text
    shown = float(re.search(r"Z = ([-0-9.e+]+)", text).group(1))  # type: ignore[union-attr]
    assert shown == pytest.approx(float(depth[y, x]), abs=1e-3)
    page.locator("#viewer-canvas").focus()
    page.keyboard.press("ArrowRight")  # the keyboard moves the read-out too
    assert f"pixel ({min(x + 1, width - 1)}, {y})" in (
        page.locator("#viewer-pixel").text_content() or ""
    )
    # A/B: another frame of the job, the same layer.
    page.fill("#viewer-other", "1")
    page.click("#viewer-compare")
    page.wait_for_selector("#viewer-range:has-text('B: job')")
    page.click("#viewer-compare")
    page.wait_for_selector("#viewer-range:has-text('A: this frame')")


def test_a_second_users_jobs_are_not_listed_and_their_ids_answer_404(
    server: Server, page: Page, tokens: dict[str, str | Path]
) -> None:
    with as_user(server, str(tokens["bob"])) as bob:
        theirs = bob.post(
            "/v1/jobs", json={"scene": "die", "turntable": {"frames": 1}, "render": SMALL}
        ).json()
    page.goto(server.url + "/#/jobs")
    page.wait_for_selector("#jobs-page:has-text('of')")
    assert page.locator(job_row(page, theirs["id"])).count() == 0
    assert "bob" not in page.locator("#jobs-rows").text_content()
    page.goto(f"{server.url}/#/jobs/{theirs['id']}")
    page.wait_for_selector("#error:not([hidden])")
    assert f"no job {theirs['id']!r}".replace("'", "") in page.locator(
        "#error"
    ).text_content().replace("'", "")
    page.goto(f"{server.url}/#/jobs/{theirs['id']}/frames/0")
    page.wait_for_selector("#error:has-text('no job')")


def test_usage_shows_against_quotas_and_signing_out_ends_the_session(
    browser: Browser, server: Server, tokens: dict[str, str | Path]
) -> None:
    context = browser.new_context()
    try:
        sign_in(context, server, str(tokens["bob"]))
        page = context.new_page()
        page.goto(server.url + "/#/account")
        page.wait_for_selector("#usage-rows tr")
        assert "Signed in as bob" in page.locator("#account-who").text_content()
        assert "Frames asked for in 24 h" in page.locator("#usage-rows").text_content()
        page.click("#account-sign-out")
        page.wait_for_selector("#account-who:has-text('Signed out')")
        assert not [c for c in context.cookies() if c["name"] == "arcball_session" and c["value"]]
    finally:
        context.close()


def test_every_view_is_labelled_and_axe_finds_no_violation(
    server: Server, page: Page, alice: httpx.Client
) -> None:
    body = {"scene": "die", "turntable": {"frames": 1}, "render": SMALL}
    job_id = wait_for(alice, alice.post("/v1/jobs", json=body).json()["id"], ("succeeded",))["id"]
    views = ("", "#/jobs", f"#/jobs/{job_id}", f"#/jobs/{job_id}/frames/0", "#/models", "#/new")
    for view in (*views, "#/account"):
        page.goto(f"{server.url}/{view}")
        page.wait_for_timeout(300)
        page.add_script_tag(path=str(AXE))
        found = page.evaluate("async () => (await axe.run(document)).violations")
        serious = [
            (v["id"], v["help"], len(v["nodes"]))
            for v in found
            if v["impact"] in ("serious", "critical")
        ]
        assert not serious, (view, serious)
        # Every control a person can reach has a name a screen reader says.
        unnamed = page.evaluate(
            """() => [...document.querySelectorAll('button, input, select, a, canvas[tabindex]')]
                .filter((e) => e.offsetParent !== null)
                .filter((e) => !(e.labels?.length || e.getAttribute('aria-label') || e.textContent.trim()))
                .map((e) => e.id || e.outerHTML.slice(0, 60))"""
        )
        assert not unnamed, (view, unnamed)


@pytest.fixture(scope="module")
def crowded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """A service whose queue holds one job, and that lets one owner ask for 500 frames a day."""
    limits = tmp_path_factory.mktemp("crowded") / "limits.json"
    limits.write_text(json.dumps({"max_queued": 1, "max_running": 1, "max_frames_per_day": 500}))
    running = Server(limits.parent / "data", "--workers", "1", "--limits", str(limits)).start()
    yield running
    running.stop()


def test_a_full_queue_and_a_spent_quota_are_shown_in_words(
    browser: Browser, crowded: Server
) -> None:
    client = httpx.Client(base_url=crowded.url, timeout=30)
    busy = client.post(
        "/v1/jobs",
        json={"scene": "knot", "turntable": {"frames": 400}, "render": {**SMALL, "spp": 32}},
    ).json()
    wait_for(client, busy["id"], ("running",))
    waiting = client.post(
        "/v1/jobs", json={"scene": "die", "turntable": {"frames": 1}, "render": SMALL}
    ).json()
    page = browser.new_page()
    try:
        open_form(page, crowded.url)
        page.select_option("#form-kind", "turntable")
        page.fill("#form-frames", "200")
        page.wait_for_selector("#render-form[data-priced='200']")
        page.click("#form-submit")  # the queue is full: 503
        page.wait_for_selector("#service-state[data-status='503']:not([hidden])")
        assert "the queue is full" in page.locator("#service-state").text_content()
        assert page.locator("#form-frames").input_value() == "200"  # nothing typed is lost
        client.post(f"/v1/jobs/{waiting['id']}/cancel")
        page.click("#form-submit")  # room in the queue, but 400 + 1 + 200 frames today: 429
        page.wait_for_selector("#service-state[data-status='429']:not([hidden])")
        words = page.locator("#service-state").text_content() or ""
        assert "quota" in words.lower() and "Try again in" in words
    finally:
        page.close()
        client.post(f"/v1/jobs/{busy['id']}/cancel")
        client.close()
