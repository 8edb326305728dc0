// @ts-check
// Pointer input — mouse, pen and touch alike — and the modifier keys, fed to the recorder.

import { updateRecordingControls } from "./controls.js";
import { clearError, input, select, showError } from "./dom.js";
import { canvas, preview, recorder, state } from "./page.js";
import { stopReplay } from "./replay.js";
import { requestDraw } from "./view.js";

/** @param {PointerEvent} event */
function canvasPoint(event) {
  const rect = canvas.getBoundingClientRect();
  return [event.clientX - rect.left - canvas.clientLeft, event.clientY - rect.top - canvas.clientTop];
}

// An event's timeStamp is on the performance.now() clock, taken when the event happened.
/** @param {Event} event */
const eventTime = (event) => event.timeStamp || performance.now();

/** @param {PointerEvent} event */
function strokeSettings(event) {
  const constraint = event.shiftKey
    ? "nearest-view"
    : event.ctrlKey || event.metaKey
      ? "nearest-body"
      : select("constraint").value || null;
  if (!input("spin").checked) return { constraint, spin: null };
  const deceleration = Number(input("deceleration").value);
  if (!(deceleration > 0)) {
    throw new Error("Slowing must be a positive number of degrees per second squared.");
  }
  return { constraint, spin: { deceleration_deg_s2: deceleration } };
}

/** @param {PointerEvent} event */
function press(event) {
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
  stopReplay();
  canvas.setPointerCapture(event.pointerId);
  state.pointerId = event.pointerId;
  const [x, y] = canvasPoint(event);
  const view = {
    viewport: { width: state.width, height: state.height },
    ball: state.ball,
    mode: select("mode").value,
    viewOrientation: preview.viewOrientation,
  };
  recorder.press(x, y, eventTime(event), view, settings);
  updateRecordingControls();
  requestDraw();
}

/** @param {PointerEvent} event */
function move(event) {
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
}

/** @param {PointerEvent} event */
function release(event) {
  if (event.pointerId !== state.pointerId) return;
  const [x, y] = canvasPoint(event);
  recorder.release(x, y, eventTime(event), state.ball);
  state.pointerId = null;
  updateRecordingControls();
  requestDraw();
}

export function installInput() {
  canvas.addEventListener("pointerdown", press);
  canvas.addEventListener("pointermove", move);
  canvas.addEventListener("pointerup", release);
  canvas.addEventListener("pointercancel", release);
  canvas.addEventListener("pointerleave", () => {
    state.hover = null;
    requestDraw();
  });
  canvas.addEventListener("contextmenu", (event) => event.preventDefault()); // Ctrl-click on macOS
  for (const type of ["keydown", "keyup"]) {
    window.addEventListener(type, (event) => {
      const keys = /** @type {KeyboardEvent} */ (event);
      const next = { shift: keys.shiftKey, ctrl: keys.ctrlKey || keys.metaKey };
      if (next.shift !== state.modifiers.shift || next.ctrl !== state.modifiers.ctrl) {
        state.modifiers = next;
        requestDraw();
      }
    });
  }
}
