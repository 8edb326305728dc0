// The page: a live arcball over a preview of the scene, a recorder of drag paths, and a render
// panel that sends the recording to the service and shows the frames it makes.

import {
  axisAngleFromQuaternion,
  ballCoordinates,
  bodyAxes,
  dot3,
  liftToBall,
  nearestAxis,
  orientationAt,
  quaternionConjugate,
  quaternionMultiply,
  sampleOrientations,
} from "./arcball.js";
import { drawFeedback } from "./feedback.js";
import { ScenePreview } from "./preview.js";
import { DragRecorder } from "./recorder.js";
import * as service from "./service.js";

const $ = (id) => document.getElementById(id);
const canvas = $("view");
const preview = new ScenePreview(canvas);
const recorder = new DragRecorder();
const VIEW_AXES = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];

const state = {
  width: 0,
  height: 0,
  ball: { center: [0, 0], radius: 1 }, // CSS pixels, following the canvas
  pointerId: null,
  hover: null, // [x, y] of the pointer over the canvas, when not dragging
  modifiers: { shift: false, ctrl: false },
  replay: null, // { start, motion, samples } while replaying
  drawPending: false,
  stopFollowing: null,
  job: null,
  flipTimer: null,
};

// ---- errors, in words ----

function showError(error) {
  const box = $("error");
  box.textContent = error instanceof Error ? error.message : String(error);
  box.hidden = false;
}

function clearError() {
  $("error").hidden = true;
  $("error").textContent = "";
}

// ---- the canvas, and the ball that follows it ----

function applyAspect() {
  const [w, h] = $("size").value.split("x").map(Number);
  // The preview keeps the render's shape, so it frames the model as the frames will.
  canvas.style.aspectRatio = `${w} / ${h}`;
  canvas.style.maxWidth = `calc(75vh * ${w / h})`; // at most three quarters of the window high
}

function resize() {
  // The drawing surface: the canvas inside its border, in CSS pixels.
  const width = canvas.clientWidth;
  const height = canvas.clientHeight;
  if (width === 0 || height === 0) return;
  const ratio = window.devicePixelRatio || 1;
  state.width = width;
  state.height = height;
  canvas.width = Math.round(width * ratio);
  canvas.height = Math.round(height * ratio);
  preview.context.setTransform(ratio, 0, 0, ratio, 0, 0);
  // The ball is the canvas's, not the window's: it follows any change of the canvas's size.
  state.ball = { center: [width / 2, height / 2], radius: Math.min(width, height) / 2 };
  requestDraw();
}

new ResizeObserver(resize).observe(canvas);

function requestDraw() {
  if (state.drawPending) return;
  state.drawPending = true;
  requestAnimationFrame(draw);
}

// ---- drawing ----

/** The constraint a press would use now: a modifier key wins over the menu. */
function pendingConstraint() {
  if (state.modifiers.shift) return "nearest-view";
  if (state.modifiers.ctrl) return "nearest-body";
  return $("constraint").value || null;
}

function candidateAxes(constraint, bodyInView) {
  if (constraint === null) return [];
  const [kind, which] = constraint.split("-");
  const axes = kind === "body" || which === "body" ? bodyAxes(bodyInView) : VIEW_AXES;
  return kind === "nearest" ? axes : [axes["xyz".indexOf(which)]];
}

function feedbackState(orientation, cursor) {
  const ball = state.ball;
  const bodyInView = quaternionMultiply(quaternionConjugate(preview.viewOrientation), orientation);
  if (recorder.isDragging) {
    const { points, axis, bodyInView: pressBody } = recorder.motion;
    const axes = candidateAxes(recorder.stroke.constraint, pressBody);
    const chosen = axis ? axes.findIndex((a) => dot3(a, axis) > 1 - 1e-12) : -1;
    return { ball, axes, chosen, press: points[0], current: points.at(-1), cursor };
  }
  const axes = candidateAxes(pendingConstraint(), bodyInView);
  let chosen = axes.length === 1 ? 0 : -1;
  if (axes.length > 1 && state.hover) {
    const p = liftToBall(ballCoordinates(state.hover, ball.center, ball.radius), $("mode").value);
    chosen = nearestAxis(p, axes);
  }
  return { ball, axes, chosen, press: null, current: null, cursor };
}

function currentOrientation(now) {
  if (!state.replay) return { orientation: recorder.orientationAt(now), cursor: null };
  const { start, motion, samples } = state.replay;
  const t = (now - start) / 1000;
  if (t > motion.times.at(-1)) {
    state.replay = null;
    updateRecordingControls();
    return { orientation: motion.orientations.at(-1), cursor: null };
  }
  return { orientation: orientationAt(motion, t), cursor: replayCursor(samples, t) };
}

/** Where the pointer was at recording time t (during a stroke), in today's canvas pixels. */
function replayCursor(strokes, t) {
  const recorded = recorder.drag.ball;
  for (const samples of strokes) {
    if (t < samples[0][0] || t > samples.at(-1)[0]) continue;
    const sample = samples.findLast((s) => s[0] <= t);
    const [bx, by] = ballCoordinates([sample[1], sample[2]], recorded.center, recorded.radius);
    return [state.ball.center[0] + state.ball.radius * bx, state.ball.center[1] - state.ball.radius * by];
  }
  return null;
}

function draw(now) {
  state.drawPending = false;
  const { orientation, cursor } = currentOrientation(now);
  preview.draw(orientation, state.width, state.height);
  drawFeedback(preview.context, feedbackState(orientation, cursor));
  showOrientation(orientation);
  if (state.replay || recorder.spinningAt(now)) requestDraw();
}

function showOrientation(q) {
  const { axis, angle } = axisAngleFromQuaternion(q);
  const f = (v) => v.toFixed(3);
  $("readout").textContent =
    `orientation [${q.map(f).join(", ")}]: ${((angle * 180) / Math.PI).toFixed(1)}° about (${axis.map(f).join(", ")})`;
  // Full precision for whoever checks the page against the service's own math.
  canvas.dataset.orientation = JSON.stringify(q);
}

// ---- pointer input: mouse, pen and touch alike ----

function canvasPoint(event) {
  const rect = canvas.getBoundingClientRect();
  return [event.clientX - rect.left - canvas.clientLeft, event.clientY - rect.top - canvas.clientTop];
}

// An event's timeStamp is on the performance.now() clock, taken when the event happened.
const eventTime = (event) => event.timeStamp || performance.now();

function strokeSettings(event) {
  const constraint = event.shiftKey
    ? "nearest-view"
    : event.ctrlKey || event.metaKey
      ? "nearest-body"
      : $("constraint").value || null;
  if (!$("spin").checked) return { constraint, spin: null };
  const deceleration = Number($("deceleration").value);
  if (!(deceleration > 0)) {
    throw new Error("Slowing must be a positive number of degrees per second squared.");
  }
  return { constraint, spin: { deceleration_deg_s2: deceleration } };
}

canvas.addEventListener("pointerdown", (event) => {
  if (state.pointerId !== null || event.button !== 0 || !preview.mesh) return;
  event.preventDefault();
  let settings;
  try {
    settings = strokeSettings(event);
  } catch (error) {
    showError(error);
    return;
  }
  clearError();
  state.replay = null;
  canvas.setPointerCapture(event.pointerId);
  state.pointerId = event.pointerId;
  const [x, y] = canvasPoint(event);
  const view = {
    viewport: { width: state.width, height: state.height },
    ball: state.ball,
    mode: $("mode").value,
    viewOrientation: preview.viewOrientation,
  };
  recorder.press(x, y, eventTime(event), view, settings);
  updateRecordingControls();
  requestDraw();
});

canvas.addEventListener("pointermove", (event) => {
  if (event.pointerId !== state.pointerId) {
    state.hover = canvasPoint(event);
    requestDraw();
    return;
  }
  // Coalesced events keep every sample a fast pen or mouse gave between two frames.
  const events = event.getCoalescedEvents ? event.getCoalescedEvents() : [];
  for (const e of events.length ? events : [event]) {
    const [x, y] = canvasPoint(e);
    recorder.move(x, y, eventTime(e), state.ball);
  }
  requestDraw();
});

function endStroke(event) {
  if (event.pointerId !== state.pointerId) return;
  const [x, y] = canvasPoint(event);
  recorder.release(x, y, eventTime(event), state.ball);
  state.pointerId = null;
  updateRecordingControls();
  requestDraw();
}

canvas.addEventListener("pointerup", endStroke);
canvas.addEventListener("pointercancel", endStroke);
canvas.addEventListener("pointerleave", () => {
  state.hover = null;
  requestDraw();
});
canvas.addEventListener("contextmenu", (event) => event.preventDefault()); // Ctrl-click on macOS

for (const type of ["keydown", "keyup"]) {
  window.addEventListener(type, (event) => {
    const next = { shift: event.shiftKey, ctrl: event.ctrlKey || event.metaKey };
    if (next.shift !== state.modifiers.shift || next.ctrl !== state.modifiers.ctrl) {
      state.modifiers = next;
      requestDraw();
    }
  });
}

// ---- the recording ----

function updateRecordingControls() {
  const drag = recorder.drag;
  const empty = recorder.isEmpty;
  for (const id of ["replay", "download", "clear"]) $(id).disabled = empty || recorder.isDragging;
  $("render").disabled = empty || recorder.isDragging || state.job !== null;
  $("replay").textContent = state.replay ? "Stop" : "Replay";
  // One drag path has one mode and one camera: clear it to change either.
  for (const id of ["mode", "scene"]) {
    $(id).disabled = !empty;
    $(id).title = empty ? "" : "Clear the recording to change this";
  }
  if (empty) {
    $("recording-summary").textContent = "Nothing recorded yet.";
    return;
  }
  const samples = drag.strokes.reduce((n, s) => n + s.samples.length, 0);
  const duration = sampleOrientations(drag).times.at(-1);
  const strokes = drag.strokes.length;
  $("recording-summary").textContent =
    `${strokes} stroke${strokes === 1 ? "" : "s"}, ${samples} samples, ${duration.toFixed(2)} s of motion.`;
}

$("replay").addEventListener("click", () => {
  if (state.replay) {
    state.replay = null;
  } else {
    const samples = recorder.drag.strokes.map((s) => s.samples);
    const first = samples[0][0][0];
    state.replay = {
      start: performance.now(),
      motion: sampleOrientations(recorder.drag),
      samples: samples.map((stroke) => stroke.map(([t, x, y]) => [t - first, x, y])),
    };
  }
  updateRecordingControls();
  requestDraw();
});

$("download").addEventListener("click", () => {
  const blob = new Blob([JSON.stringify(recorder.drag, null, 1)], { type: "application/json" });
  const link = document.createElement("a");
  link.href = URL.createObjectURL(blob);
  link.download = `drag-${$("scene").value}.json`;
  link.click();
  setTimeout(() => URL.revokeObjectURL(link.href), 1000);
});

$("clear").addEventListener("click", () => {
  recorder.clear();
  state.replay = null;
  updateRecordingControls();
  requestDraw();
});

// ---- scenes ----

async function loadScene(name) {
  clearError();
  try {
    preview.setMesh(await service.previewMesh(name));
    canvas.dataset.scene = name; // the preview shows this scene (and takes drags) from now on
  } catch (error) {
    showError(error);
  }
  requestDraw();
}

async function loadScenes() {
  try {
    const scenes = await service.listScenes();
    const select = $("scene");
    for (const scene of scenes) {
      const option = new Option(scene.name, scene.name);
      option.title = scene.description;
      select.append(option);
    }
    const preferred = scenes.find((s) => s.name === "gnomon") ?? scenes[0];
    if (!preferred) throw new Error("The service has no scenes to show.");
    select.value = preferred.name;
    await loadScene(preferred.name);
  } catch (error) {
    showError(error);
  }
}

$("scene").addEventListener("change", () => loadScene($("scene").value));
$("mode").addEventListener("change", requestDraw);
$("constraint").addEventListener("change", requestDraw);
$("size").addEventListener("change", applyAspect);

// ---- rendering through the service ----

function renderRequest() {
  const [width, height] = $("size").value.split("x").map(Number);
  return {
    drag: recorder.drag,
    scene: $("scene").value,
    animation: { fps: Number($("fps").value) },
    render: { width, height, spp: Number($("spp").value), denoise: $("denoise").checked },
  };
}

function setJobStatus(text) {
  $("job-status").textContent = text;
}

function endJob() {
  state.stopFollowing?.();
  state.stopFollowing = null;
  state.job = null;
  $("cancel").hidden = true;
  updateRecordingControls();
}

$("render").addEventListener("click", async () => {
  clearError();
  stopFlipbook();
  $("results").hidden = true;
  let job;
  try {
    job = await service.submitJob(renderRequest());
  } catch (error) {
    showError(error);
    return;
  }
  state.job = job;
  updateRecordingControls();
  $("cancel").hidden = false;
  $("progress").hidden = false;
  showProgress(job, 0, job.frames_total);
  setJobStatus(`Job ${job.id}: queued, ${job.frames_total} frames.`);
  state.stopFollowing = service.followJob(job, {
    activity: (data) => setJobStatus(`Job ${job.id}: ${data.activity}.`),
    progress: (data) => showProgress(job, data.frames_done, data.frames_total),
    frameError: (data) => setJobStatus(`Job ${job.id}: frames ${data.frames.join(", ")} failed (${data.error}); retrying.`),
    status: (data) => jobStatus(job, data),
    shutdown: () => setJobStatus(`Job ${job.id}: the service is restarting; the job goes on when it is back.`),
    lost: (closed) => closed && pollJob(job),
  });
});

function showProgress(job, done, total) {
  $("progress").max = total;
  $("progress").value = done;
  if (done) setJobStatus(`Job ${job.id}: rendered ${done} of ${total} frames.`);
}

/** When the event stream is gone for good (the browser gave up on it), ask once a second. */
function pollJob(job) {
  state.stopFollowing?.();
  const timer = setInterval(async () => {
    try {
      const now = await service.getJob(job.id);
      showProgress(job, now.frames_done, now.frames_total);
      if (now.status !== "queued" && now.status !== "running") jobStatus(job, now);
    } catch (error) {
      showError(error);
    }
  }, 1000);
  state.stopFollowing = () => clearInterval(timer);
}

async function jobStatus(job, data) {
  if (data.status === "running") setJobStatus(`Job ${job.id}: running.`);
  if (data.status === "succeeded") {
    endJob();
    setJobStatus(`Job ${job.id}: done.`);
    try {
      showResults(job, await service.jobFrames(job.id));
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

$("cancel").addEventListener("click", async () => {
  if (!state.job) return;
  try {
    await service.cancelJob(state.job.id);
  } catch (error) {
    showError(error);
  }
});

// ---- the frames: a flipbook and the downloads ----

function stopFlipbook() {
  clearInterval(state.flipTimer);
  state.flipTimer = null;
}

function showFrame(frames, index) {
  $("flip-image").src = frames[index].links.png;
  $("flip-frame").value = String(index);
  $("flip-label").textContent = `frame ${index + 1} of ${frames.length}`;
}

function showResults(job, frames) {
  const rendered = frames.filter((f) => f.links && f.links.png);
  if (!rendered.length) {
    showError(new Error(`Job ${job.id} finished without frames to show.`));
    return;
  }
  for (const frame of rendered) new Image().src = frame.links.png; // preload the flipbook
  const slider = $("flip-frame");
  slider.max = String(rendered.length - 1);
  let index = 0;
  const fps = Math.min(Math.max(Number($("fps").value) || 24, 1), 60);
  const play = () => {
    stopFlipbook();
    state.flipTimer = setInterval(() => {
      index = (index + 1) % rendered.length;
      showFrame(rendered, index);
    }, 1000 / fps);
    $("flip-play").textContent = "Pause";
  };
  $("flip-play").onclick = () => {
    if (state.flipTimer) {
      stopFlipbook();
      $("flip-play").textContent = "Play";
    } else play();
  };
  slider.oninput = () => {
    stopFlipbook();
    $("flip-play").textContent = "Play";
    index = Number(slider.value);
    showFrame(rendered, index);
  };
  showFrame(rendered, 0);
  play();
  const links = [
    ["USD animation", job.links.animation],
    ["EXR frames (zip)", job.links.zip],
    ["Contact sheet", job.links.contact_sheet],
    ["Preview GIF", job.links.preview],
    ["Keyframes (JSON)", job.links.keyframes],
  ];
  $("links").replaceChildren(
    ...links.map(([label, href]) => {
      const item = document.createElement("li");
      const link = document.createElement("a");
      link.href = href;
      link.textContent = label;
      item.append(link);
      return item;
    }),
  );
  $("results").hidden = false;
}

applyAspect();
updateRecordingControls();
loadScenes();
