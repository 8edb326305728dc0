// @ts-check
// One job's view: its state kept live by the page's stream of changes, its frames as a
// flipbook and a contact sheet, its log (each frame's errors included), what can be done to
// it (cancel, retry, delete, priority), and every download.

import { button, clearError, element, input, progress, showError } from "./dom.js";
import { link } from "./format.js";
import { listen } from "./live.js";
import { go, registerView } from "./router.js";
import * as service from "./service.js";

/** @type {any} */
let job = null;
/** @type {string[]} */
let frames = [];
let shown = 0;
/** @type {ReturnType<typeof setInterval> | null} */
let player = null;
/** @type {(() => void) | null} */
let stopListening = null;
/** @type {ReturnType<typeof setTimeout> | null} */
let refreshing = null;

const ACTIVE = new Set(["queued", "running"]);

function showState() {
  const { id, kind, scene, status, activity, frames_done: done, frames_total: total, error } = job;
  element("job-title").textContent = `Job ${id.slice(0, 8)}: ${kind} of ${scene}`;
  const words = [`${status}`, activity && activity !== status ? `(${activity})` : "", `${done} of ${total} frames.`];
  if (error) words.push(`Error: ${error}`);
  element("job-summary").textContent = words.filter(Boolean).join(" ");
  element("job-view").dataset.status = status;
  progress("job-progress").max = Math.max(total, 1);
  progress("job-progress").value = done;
  button("job-cancel").disabled = !ACTIVE.has(status);
  button("job-retry").disabled = status !== "failed" && status !== "canceled";
  button("job-delete").disabled = ACTIVE.has(status);
  button("job-set-priority").disabled = !ACTIVE.has(status);
  input("job-priority").value = String(job.priority);
}

/** @param {number} index */
function showFrame(index) {
  if (!frames.length) return;
  shown = index % frames.length;
  /** @type {HTMLImageElement} */ (element("job-flip")).src = frames[shown];
  input("job-frame").value = String(shown);
  element("job-frame-label").textContent = `frame ${shown + 1} of ${frames.length}`;
}

function stopPlaying() {
  if (player !== null) clearInterval(player);
  player = null;
}

async function loadFrames() {
  const listed = await service.jobFrames(job.id);
  frames = listed.filter((/** @type {any} */ f) => f.links?.png).map((/** @type {any} */ f) => `${f.links.png}?version=${f.version ?? "final"}`);
  input("job-frame").max = String(Math.max(frames.length - 1, 0));
  button("job-inspect").disabled = frames.length === 0;
  element("job-flip").hidden = frames.length === 0;
  if (frames.length && player === null) {
    player = setInterval(() => showFrame(shown + 1), 1000 / 12);
  }
  showFrame(shown);
}

/** @param {string} href a file the job may have made: asked for with HEAD */
async function made(href) {
  const answer = await fetch(href.slice(1), { method: "HEAD", headers: { "X-Arcball-Session": "1" } });
  return answer.ok;
}

async function loadDownloads() {
  const links = [
    ["Log", job.links.log],
    ["Frames (JSON)", job.links.frames],
    ["EXR frames so far (zip)", job.links.zip],
  ];
  if (job.frames_total > 0) {
    links.push(["USD animation", job.links.animation], ["Keyframes (JSON)", job.links.keyframes]);
  }
  if (job.status === "succeeded") {
    // What a finished job makes, where this one made it (a video needs an encoder, a dataset
    // its request).
    const last = [
      ["Contact sheet", job.links.contact_sheet],
      ["Preview GIF", job.links.preview],
      ["Preview video (MP4)", job.links.video],
      ["Dataset (zip)", `${job.links.self}/dataset.zip`],
    ];
    const there = await Promise.all(last.map(([, href]) => made(href)));
    links.push(...last.filter((_, i) => there[i]));
  }
  element("job-links").replaceChildren(
    ...links.map(([label, href]) => {
      const item = document.createElement("li");
      item.append(link(href, label));
      return item;
    }),
  );
  const sheet = /** @type {HTMLImageElement} */ (element("job-sheet"));
  sheet.hidden = job.status !== "succeeded";
  if (!sheet.hidden) sheet.src = job.links.contact_sheet;
}

async function refresh() {
  try {
    element("job-log").textContent = await service.jobLog(job.id);
    await loadFrames();
    await loadDownloads();
  } catch (error) {
    showError(error);
  }
}

function refreshSoon() {
  if (refreshing !== null) return;
  refreshing = setTimeout(() => {
    refreshing = null;
    refresh();
  }, 400);
}

/** @param {any} change a `job` event */
function changed(change) {
  if (!job || change.id !== job.id) return;
  const ended = ACTIVE.has(job.status) && !ACTIVE.has(change.status);
  const more = change.frames_done !== job.frames_done;
  job = { ...job, ...change };
  showState();
  if (ended || more) refreshSoon();
}

/** @param {string[]} params */
async function show([id]) {
  clearError();
  stopPlaying();
  frames = [];
  shown = 0;
  element("job-links").replaceChildren();
  element("job-log").textContent = "";
  element("job-flip").hidden = true;
  delete element("job-view").dataset.status; // until this job's is known
  try {
    job = await service.getJob(id);
  } catch (error) {
    job = null;
    element("job-title").textContent = "No such job";
    element("job-summary").textContent = "";
    showError(error);
    return;
  }
  showState();
  stopListening ??= listen(changed);
  await refresh();
}

function hide() {
  stopPlaying();
  stopListening?.();
  stopListening = null;
}

/**
 * @param {() => Promise<any>} action
 */
async function act(action) {
  clearError();
  try {
    const answer = await action();
    if (answer && answer.id) {
      job = answer;
      showState();
      refreshSoon();
    }
  } catch (error) {
    showError(error);
  }
}

export function installJobView() {
  registerView("job", show, hide);
  button("job-cancel").addEventListener("click", () => act(() => service.cancelJob(job.id)));
  button("job-retry").addEventListener("click", () => act(() => service.retryJob(job.id)));
  button("job-set-priority").addEventListener("click", () =>
    act(() => service.setPriority(job.id, Number(input("job-priority").value))),
  );
  button("job-delete").addEventListener("click", async () => {
    clearError();
    try {
      await service.deleteJob(job.id);
      go("#/jobs");
    } catch (error) {
      showError(error);
    }
  });
  input("job-frame").addEventListener("input", () => {
    stopPlaying();
    showFrame(Number(input("job-frame").value));
  });
  button("job-inspect").addEventListener("click", () => go(`#/jobs/${job.id}/frames/${shown}`));
}
