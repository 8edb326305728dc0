// @ts-check
// The render panel: the recording sent to the service as a job, followed to its end.

import { updateRecordingControls } from "./controls.js";
import { button, clearError, element, input, progress, select, showError } from "./dom.js";
import { showFrames, showResults, stopFlipbook } from "./flipbook.js";
import { recorder, state } from "./page.js";
import * as service from "./service.js";

/** @type {(() => void) | null} */
let stopFollowing = null;

function renderRequest() {
  const [width, height] = select("size").value.split("x").map(Number);
  return {
    drag: recorder.drag,
    scene: select("scene").value,
    animation: { fps: Number(input("fps").value) },
    progressive: input("progressive").checked,
    compare_modes: input("compare").checked,
    render: {
      width,
      height,
      preset: select("preset").value,
      spp: Number(input("spp").value),
      denoise: input("denoise").checked,
    },
  };
}

/**
 * Choosing a preset shows its samples and denoising, which the person may still change.
 * (The page opens with the default preset's values already in place.)
 * @param {{name: string, spp: number, denoise: boolean}[]} presets
 */
function followPresets(presets) {
  select("preset").addEventListener("change", () => {
    const chosen = presets.find((p) => p.name === select("preset").value);
    if (!chosen) return;
    input("spp").value = String(chosen.spp);
    input("denoise").checked = chosen.denoise;
  });
  select("preset").dataset.presets = String(presets.length);
}

/** @param {string} text */
function setJobStatus(text) {
  element("job-status").textContent = text;
}

function endJob() {
  stopFollowing?.();
  stopFollowing = null;
  state.job = null;
  button("cancel").hidden = true;
  updateRecordingControls();
}

/**
 * @param {{id: string}} job
 * @param {number} done
 * @param {number} total
 */
function showProgress(job, done, total) {
  progress("progress").max = total;
  progress("progress").value = done;
  if (done) setJobStatus(`Job ${job.id}: rendered ${done} of ${total} frames.`);
}

/**
 * When the event stream is gone for good (the browser gave up on it), ask once a second.
 * @param {any} job
 * @param {{compare_modes: boolean}} request
 */
function pollJob(job, request) {
  stopFollowing?.();
  const timer = setInterval(async () => {
    try {
      const now = await service.getJob(job.id);
      showProgress(job, now.frames_done, now.frames_total);
      if (now.status !== "queued" && now.status !== "running") jobStatus(job, now, request);
    } catch (error) {
      showError(error);
    }
  }, 1000);
  stopFollowing = () => clearInterval(timer);
}

/**
 * @param {any} job
 * @param {{status: string, error?: string | null}} data
 * @param {{compare_modes: boolean}} request
 */
async function jobStatus(job, data, request) {
  if (data.status === "running") setJobStatus(`Job ${job.id}: running.`);
  if (data.status === "succeeded") {
    endJob();
    setJobStatus(`Job ${job.id}: done.`);
    try {
      const frames = await service.jobFrames(job.id);
      showResults(job, frames, Number(input("fps").value), request.compare_modes);
    } catch (error) {
      showError(error);
    }
  } else if (data.status === "failed") {
    endJob();
    setJobStatus(`Job ${job.id}: failed.`);
    showError(new Error(`The render failed: ${data.error ?? "no reason given"} (log: ${job.links.log})`));
  } else if (data.status === "canceled") {
    endJob();
    setJobStatus(`Job ${job.id}: cancelled.`);
  }
}

/** @type {ReturnType<typeof setTimeout> | null} */
let refreshing = null;

/**
 * A progressive job's frames as they are so far, drafts and finals, at most twice a second.
 * @param {any} job
 */
function refreshFlipbook(job) {
  if (refreshing !== null) return;
  refreshing = setTimeout(async () => {
    refreshing = null;
    try {
      showFrames(job, await service.jobFrames(job.id), Number(input("fps").value));
    } catch (error) {
      showError(error);
    }
  }, 500);
}

async function submit() {
  clearError();
  stopFlipbook();
  element("results").hidden = true;
  const request = renderRequest();
  let job;
  try {
    job = await service.submitJob(request);
  } catch (error) {
    showError(error);
    return;
  }
  state.job = job;
  updateRecordingControls();
  button("cancel").hidden = false;
  progress("progress").hidden = false;
  showProgress(job, 0, job.frames_total);
  setJobStatus(`Job ${job.id}: queued, ${job.frames_total} frames.`);
  stopFollowing = service.followJob(job, {
    activity: (data) => setJobStatus(`Job ${job.id}: ${data.activity}.`),
    progress: (data) => {
      showProgress(job, data.frames_done, data.frames_total);
      if (request.progressive) refreshFlipbook(job);
    },
    draft: (data) => {
      setJobStatus(`Job ${job.id}: drafted ${data.drafts_done} of ${data.frames_total} frames.`);
      refreshFlipbook(job);
    },
    frameError: (data) =>
      setJobStatus(`Job ${job.id}: frames ${data.frames.join(", ")} failed (${data.error}); retrying.`),
    status: (data) => jobStatus(job, data, request),
    shutdown: () => setJobStatus(`Job ${job.id}: the service is restarting; the job goes on when it is back.`),
    lost: (closed) => closed && pollJob(job, request),
  });
}

async function cancel() {
  if (!state.job) return;
  try {
    await service.cancelJob(state.job.id);
  } catch (error) {
    showError(error);
  }
}

export function installJobs() {
  button("render").addEventListener("click", submit);
  button("cancel").addEventListener("click", cancel);
  service.listPresets().then(followPresets, showError);
}
