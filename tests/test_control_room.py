"""The page as the service's control room, in a real headless Chromium against a real server
that really renders: the jobs list and its live bars, one job's page and its actions, the
forms, the models, the EXR viewer, the account, refusals in words, and an axe-core audit;
then the routes it stands on, over HTTP alone (prices, the one stream of job changes, the
batches listed, a frame's layers as float32).

Alice uses the page (signed in through its account view, as a person would); Bob is the
other user whose jobs she must never see.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import threading
import time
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
    names = {"alice": False, "bob": False, "root": True}  # root is an admin
    return {"data": data, **{name: make_token(data, name, admin) for name, admin in names.items()}}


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
def users(server: Server, tokens: dict[str, str | Path]) -> Iterator[dict[str, httpx.Client]]:
    """HTTP clients of Alice, Bob and an admin."""
    clients = {name: as_user(server, str(tokens[name])) for name in ("alice", "bob", "root")}
    yield clients
    for client in clients.values():
        client.close()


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
def page(context: BrowserContext) -> Iterator[Page]:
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
    yield opened  # each test opens the view it needs
    opened.close()
    assert not problems, problems


def job_row(page: Page, job_id: str, status: str = "") -> str:
    return f"#jobs-rows tr[data-job='{job_id}']" + (f"[data-status='{status}']" if status else "")


def test_a_job_submitted_with_the_cli_appears_and_its_bar_moves_to_done(
    server: Server, page: Page, tokens: dict[str, str | Path]
) -> None:
    streams: list[str] = []
    page.on("request", lambda r: streams.append(r.url) if "events" in r.url else None)
    # The list answers 3 s late, as a busy service might: the stream's changes come
    # while it is read, and neither may hide the other's.
    page.route("**/v1/jobs?*", lambda route: (time.sleep(3.0), route.continue_()))
    page.goto(server.url + "/#/jobs")
    page.wait_for_selector("body[data-live='on']")  # the one stream is open
    command = [str(BIN / "arcball-render"), "submit", "--turntable", "12", "--scene", "die",
               "--server", server.url, "--width", "48", "--height", "36", "--spp", "4"]  # fmt: skip
    env = {**os.environ, "ARCBALL_TOKEN": str(tokens["alice"])}
    made = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
    job_id = json.loads(made.stdout)["id"]
    page.wait_for_selector(job_row(page, job_id), timeout=10_000)
    # From here on the stream moves the row in place: the list is not read again, and the
    # row stays the same element.
    page.locator(job_row(page, job_id)).evaluate("row => row.dataset.watched = 'yes'")
    reads: list[str] = []
    page.on("request", lambda r: reads.append(r.url) if "/v1/jobs?" in r.url else None)
    page.wait_for_selector(
        job_row(page, job_id, "succeeded") + "[data-watched='yes']", timeout=60_000
    )
    assert reads == []
    bar = page.locator(job_row(page, job_id) + " progress")
    assert bar.evaluate("b => [b.value, b.max]") == [12, 12]
    cells = page.locator(job_row(page, job_id) + " td").all_text_contents()
    assert cells[2:5] == ["turntable", "die", "succeeded"] and cells[6] == "alice"
    page.wait_for_selector(job_row(page, job_id) + " img.thumb")
    # One event stream for the whole list, never one a row.
    assert streams == [server.url + "/v1/events"]


def test_the_list_is_filtered_by_status_and_paged(
    server: Server, page: Page, alice: httpx.Client
) -> None:
    body = {"scene": "die", "turntable": {"frames": 1}, "render": SMALL}
    for _ in range(27):  # canceled at once: more than a page of 25, for nothing rendered
        job_id = alice.post("/v1/jobs", json=body).json()["id"]
        assert alice.post(f"/v1/jobs/{job_id}/cancel").status_code == 200
    for job_id in (j["id"] for j in alice.get("/v1/jobs", params={"limit": 200}).json()["items"]):
        wait_for(alice, job_id, ("succeeded", "failed", "canceled"))
    canceled = alice.get("/v1/jobs", params={"status": "canceled", "limit": 200}).json()
    total = canceled["total"]
    assert total >= 26
    page.goto(server.url + "/#/jobs")
    page.select_option("#jobs-per-page", "25")
    page.select_option("#jobs-status", "canceled")
    page.wait_for_selector(f"#jobs-page:has-text('1–25 of {total}')")
    rows = page.locator("#jobs-rows tr")
    first = [rows.nth(k).get_attribute("data-job") for k in range(rows.count())]
    statuses = {rows.nth(k).get_attribute("data-status") for k in range(rows.count())}
    assert len(first) == 25 and statuses == {"canceled"}
    assert page.is_disabled("#jobs-previous")
    page.click("#jobs-next")
    page.wait_for_selector(f"#jobs-page:has-text('26–{total} of {total}')")
    second = [rows.nth(k).get_attribute("data-job") for k in range(rows.count())]
    assert first + second == [job["id"] for job in canceled["items"]]  # newest first, once each
    assert page.is_disabled("#jobs-next")
    page.click("#jobs-previous")
    page.wait_for_selector(f"#jobs-page:has-text('1–25 of {total}')")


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


def test_a_batch_from_its_form_is_priced_whole_and_listed_with_its_progress(
    server: Server, page: Page, alice: httpx.Client
) -> None:
    open_form(page, server.url)
    page.select_option("#form-kind", "batch")
    page.select_option("#form-scenes", ["die", "gnomon"])
    page.select_option("#form-size", "64x48")
    page.fill("#form-spp", "1")
    page.fill("#form-spp-list", "2")
    page.fill("#form-frames", "2")
    page.wait_for_selector("#render-form[data-priced='8']")  # 2 scenes × 2 renders × 2 frames
    assert "4 jobs" in page.locator("#form-price").text_content()
    page.click("#form-submit")
    page.wait_for_url(re.compile(r"#/jobs$"))
    batch = page.locator("#batches-rows tr[data-batch]").first
    batch.wait_for()
    batch_id = batch.get_attribute("data-batch")
    jobs = alice.get(f"/v1/batches/{batch_id}").json()["jobs"]
    assert sorted(j["scene"] for j in jobs) == ["die", "die", "gnomon", "gnomon"]
    for job in jobs:
        wait_for(alice, job["id"], ("succeeded",))
    page.reload()
    page.wait_for_selector(f"#batches-rows tr[data-batch='{batch_id}'] td:has-text('succeeded')")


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
        client.post(f"/v1/jobs/{busy['id']}/cancel")
        page.goto(crowded.url + "/#/jobs")
        page.wait_for_selector("body[data-live='on']")
        crowded.stop()  # the page is told, over its stream, that the service stops
        page.wait_for_selector("#service-state[data-status='stopping']:not([hidden])")
        assert "The service is stopping" in page.locator("#service-state").text_content()
    finally:
        page.close()
        client.close()


# The routes the views stand on, over HTTP alone.


def test_a_job_is_priced_as_it_would_be_admitted_and_nothing_is_queued(
    users: dict[str, httpx.Client],
) -> None:
    alice = users["alice"]
    before = alice.get("/v1/jobs").json()["total"]
    orbit = {"scene": "gnomon", "orbit": {"views": 6, "pattern": "ring"}, "render": SMALL}
    price = alice.post("/v1/jobs/price", json=orbit).json()
    assert (price["frames"], price["pixels"], price["spp"]) == (6, 32 * 24, 2)
    assert price["pixel_samples"] == 6 * 32 * 24 * 2
    assert price["limits"]["max_frames"] == 2000
    directions = np.array(price["directions"])
    assert directions.shape == (6, 3) and np.allclose(np.linalg.norm(directions, axis=1), 1)
    assert np.allclose(directions[:, 1], 0)  # a ring at the band's middle: the equator
    turntable = {"scene": "die", "turntable": {"frames": 9}, "render": SMALL}
    assert alice.post("/v1/jobs/price", json=turntable).json()["directions"] is None
    refused = alice.post("/v1/jobs/price", json={**orbit, "orbit": {"views": 3000}})
    assert refused.status_code == 422
    assert refused.json()["errors"][0]["path"] == "orbit.views"
    unknown = alice.post("/v1/jobs/price", json={**turntable, "scene": "asset:" + "0" * 64})
    assert unknown.status_code == 422 and "upload the model first" in unknown.text
    assert alice.get("/v1/jobs").json()["total"] == before


def test_a_batch_is_priced_summed_and_its_refusal_names_the_scene_and_render(
    users: dict[str, httpx.Client],
) -> None:
    batch = {"scenes": ["die", "globe"], "turntable": {"frames": 4},
             "renders": [SMALL, {**SMALL, "spp": 8}]}  # fmt: skip
    price = users["alice"].post("/v1/batches/price", json=batch).json()
    assert (price["jobs"], price["frames"]) == (4, 16)
    assert price["pixel_samples"] == 4 * 32 * 24 * (2 + 8) * 2
    bad = {**batch, "renders": [SMALL, {**SMALL, "width": 4096, "height": 4096}]}
    refused = users["alice"].post("/v1/batches/price", json=bad)
    assert refused.status_code == 422
    assert refused.json()["errors"][0]["path"].startswith("renders[1]")


def read_events(client: httpx.Client, seconds: float, into: list[dict]) -> None:
    """The ``job`` events of ``GET /v1/events`` until ``seconds`` pass with none."""
    try:
        with client.stream("GET", "/v1/events", timeout=httpx.Timeout(5, read=seconds)) as stream:
            kind = None
            for line in stream.iter_lines():
                if line.startswith("event: "):
                    kind = line.removeprefix("event: ")
                elif line.startswith("data: ") and kind == "job":
                    into.append(json.loads(line.removeprefix("data: ")))
    except httpx.ReadTimeout:
        return  # quiet for long enough: every change has been sent


def test_one_stream_carries_every_change_to_the_callers_jobs_and_no_one_elses(
    users: dict[str, httpx.Client],
) -> None:
    seen: dict[str, list[dict]] = {"alice": [], "bob": [], "root": []}
    readers = [
        threading.Thread(target=read_events, args=(users[name], 4.0, seen[name])) for name in seen
    ]
    for reader in readers:
        reader.start()
    time.sleep(1.0)
    body = {"scene": "die", "turntable": {"frames": 3}, "render": SMALL}
    first, second = (users["alice"].post("/v1/jobs", json=body).json()["id"] for _ in range(2))
    wait_for(users["alice"], second, ("succeeded",))
    for reader in readers:
        reader.join()
    mine = [e for e in seen["alice"] if e["id"] == first]
    assert mine[-1]["status"] == "succeeded" and mine[-1]["frames_done"] == 3
    assert [e["frames_done"] for e in mine] == sorted(e["frames_done"] for e in mine)
    assert {e["id"] for e in seen["alice"]} >= {first, second}
    assert not [e for e in seen["bob"] if e["id"] in (first, second)]  # not bob's
    assert {e["id"] for e in seen["root"]} >= {first, second}  # an admin sees everyone's
    # Each change once: the overlap that rereads recent changes sends none twice.
    stamps = [(e["id"], e["updated_at"]) for e in seen["alice"]]
    assert len(stamps) == len(set(stamps))


def test_batches_are_listed_with_their_combined_progress(users: dict[str, httpx.Client]) -> None:
    bob = users["bob"]
    body = {"scenes": ["die", "gnomon"], "turntable": {"frames": 2}, "renders": [SMALL]}
    made = bob.post("/v1/batches", json=body).json()
    for job in made["jobs"]:
        wait_for(bob, job["id"], ("succeeded",))
    listed = bob.get("/v1/batches").json()
    entry = next(b for b in listed["items"] if b["id"] == made["id"])
    assert (entry["id"], entry["jobs"], entry["status"]) == (made["id"], 2, "succeeded")
    assert (entry["frames_done"], entry["frames_total"]) == (4, 4)
    assert all(b["id"] != made["id"] for b in users["alice"].get("/v1/batches").json()["items"])
    assert users["root"].get("/v1/batches").json()["total"] >= 1


def test_a_frames_layers_are_its_exrs_channels_as_float32(
    users: dict[str, httpx.Client], tmp_path: Path
) -> None:
    alice = users["alice"]
    body = {
        "scene": "globe",
        "orbit": {"views": 1},
        "render": {**SMALL, "aovs": ["depth", "normal"]},
    }
    job_id = alice.post("/v1/jobs", json=body).json()["id"]
    wait_for(alice, job_id, ("succeeded",))
    listed = alice.get(f"/v1/jobs/{job_id}/frames/0/layers").json()
    assert (listed["width"], listed["height"], listed["version"]) == (32, 24, "final")
    layers = {layer["name"]: layer for layer in listed["layers"]}
    assert {n: layers[n]["channels"] for n in layers} == {
        "rgba": ["R", "G", "B", "A"], "depth": ["Z"], "normal": ["N.X", "N.Y", "N.Z"]
    }  # fmt: skip
    exr = tmp_path / "frame.exr"
    exr.write_bytes(alice.get(f"/v1/jobs/{job_id}/frames/0.exr").content)
    image = oiio.ImageBuf(str(exr))
    pixels = np.asarray(image.get_pixels(oiio.FLOAT))
    names = list(image.spec().channelnames)
    for name in ("rgba", "depth", "normal"):
        answer = alice.get(layers[name]["href"])
        assert answer.headers["content-type"] == "application/octet-stream"
        shape = (int(answer.headers["X-Arcball-Height"]), int(answer.headers["X-Arcball-Width"]))
        channels = answer.headers["X-Arcball-Channels"].split(",")
        values = np.frombuffer(answer.content, "<f4").reshape(*shape, len(channels))
        expected = pixels[..., [names.index(c) for c in channels]]
        assert np.array_equal(values, expected), name
        low, high = (float(v) for v in answer.headers["X-Arcball-Range"].split())
        assert (low, high) == (float(expected.min()), float(expected.max()))
    thumbnail = alice.get(f"/v1/jobs/{job_id}/frames/0/thumb.png")
    assert thumbnail.headers["content-type"] == "image/png"
    (tmp_path / "thumb.png").write_bytes(thumbnail.content)
    shown = oiio.ImageBuf(str(tmp_path / "thumb.png")).spec()
    assert max(shown.width, shown.height) <= 160 and shown.width / shown.height == 32 / 24
    assert alice.get(f"/v1/jobs/{job_id}/frames/0/layers/albedo").status_code == 404
    assert alice.get(f"/v1/jobs/{job_id}/frames/0/layers/..%2Fx").status_code in (404, 422)
    assert alice.get(f"/v1/jobs/{job_id}/frames/5/layers").status_code == 404
    assert users["bob"].get(f"/v1/jobs/{job_id}/frames/0/layers").status_code == 404
