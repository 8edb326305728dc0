// @ts-check
// The canvas: its size and the ball that follows it, and each frame drawn — the preview at
// the orientation of now (live, spinning or replayed) and the arcball's feedback over it.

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
  VIEW_AXES,
} from "./arcball.js";
import { updateRecordingControls } from "./controls.js";
import { element, select } from "./dom.js";
import { drawFeedback } from "./feedback.js";
import { canvas, preview, recorder, state } from "./page.js";
import { replaying, stopReplay } from "./replay.js";

let drawPending = false;

export function applyAspect() {
  const [w, h] = select("size").value.split("x").map(Number);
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

export function installView() {
  new ResizeObserver(resize).observe(canvas);
  applyAspect();
  select("size").addEventListener("change", applyAspect);
  select("mode").addEventListener("change", requestDraw);
  select("constraint").addEventListener("change", requestDraw);
}

export function requestDraw() {
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame(draw);
}

/** The constraint a press would use now: a modifier key wins over the menu. */
function pendingConstraint() {
  if (state.modifiers.shift) return "nearest-view";
  if (state.modifiers.ctrl) return "nearest-body";
  return select("constraint").value || null;
}

/**
 * @param {string | null} constraint
 * @param {number[]} bodyInView
 */
function candidateAxes(constraint, bodyInView) {
  if (constraint === null) return [];
  const [kind, which] = constraint.split("-");
  const axes = kind === "body" || which === "body" ? bodyAxes(bodyInView) : VIEW_AXES;
  return kind === "nearest" ? axes : [axes["xyz".indexOf(which)]];
}

/**
 * @param {number[]} orientation
 * @param {number[] | null} cursor
 */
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
    const p = liftToBall(ballCoordinates(state.hover, ball.center, ball.radius), select("mode").value);
    chosen = nearestAxis(p, axes);
  }
  return { ball, axes, chosen, press: null, current: null, cursor };
}

/** @param {number} now */
function currentOrientation(now) {
  const replay = replaying();
  if (!replay) return { orientation: recorder.orientationAt(now), cursor: null };
  const { start, motion, samples } = replay;
  const t = (now - start) / 1000;
  if (t > (motion.times.at(-1) ?? 0)) {
    stopReplay();
    updateRecordingControls();
    return { orientation: motion.orientations.at(-1) ?? [1, 0, 0, 0], cursor: null };
  }
  return { orientation: orientationAt(motion, t), cursor: replayCursor(samples, t) };
}

/**
 * Where the pointer was at recording time t (during a stroke), in today's canvas pixels.
 * @param {number[][][]} strokes
 * @param {number} t
 */
function replayCursor(strokes, t) {
  const recorded = recorder.drag.ball;
  for (const samples of strokes) {
    if (t < samples[0][0] || t > (samples.at(-1)?.[0] ?? 0)) continue;
    const sample = samples.findLast((s) => s[0] <= t) ?? samples[0];
    const [bx, by] = ballCoordinates([sample[1], sample[2]], recorded.center, recorded.radius);
    return [state.ball.center[0] + state.ball.radius * bx, state.ball.center[1] - state.ball.radius * by];
  }
  return null;
}

/** @param {number} now */
function draw(now) {
  drawPending = false;
  const { orientation, cursor } = currentOrientation(now);
  preview.draw(orientation, state.width, state.height);
  drawFeedback(preview.context, feedbackState(orientation, cursor));
  showOrientation(orientation);
  if (replaying() || recorder.spinningAt(now)) requestDraw();
}

/** @param {number[]} q */
function showOrientation(q) {
  const { axis, angle } = axisAngleFromQuaternion(q);
  /** @param {number} v */
  const f = (v) => v.toFixed(3);
  element("readout").textContent =
    `orientation [${q.map(f).join(", ")}]: ${((angle * 180) / Math.PI).toFixed(1)}° about (${axis.map(f).join(", ")})`;
  // Full precision for whoever checks the page against the service's own math.
  canvas.dataset.orientation = JSON.stringify(q);
}
