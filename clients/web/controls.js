// @ts-check
// Which controls can be used now: they follow the recording, the replay and the job.

import { sampleOrientations } from "./arcball.js";
import { button, element } from "./dom.js";
import { recorder, state } from "./page.js";
import { replaying } from "./replay.js";

export function updateRecordingControls() {
  const drag = recorder.drag;
  const empty = recorder.isEmpty;
  for (const id of ["replay", "download", "clear", "analyse"]) {
    button(id).disabled = empty || recorder.isDragging;
  }
  button("render").disabled = empty || recorder.isDragging || state.job !== null;
  button("replay").textContent = replaying() ? "Stop" : "Replay";
  // One drag path has one mode and one camera: clear it to change either.
  for (const id of ["mode", "scene", "model-file"]) {
    const control = /** @type {HTMLSelectElement | HTMLInputElement} */ (element(id));
    control.disabled = !empty;
    control.title = empty ? "" : "Clear the recording to change this";
  }
  element("frame").classList.toggle("locked", !empty);
  if (empty || drag === null) {
    element("recording-summary").textContent = "Nothing recorded yet.";
    return;
  }
  const samples = drag.strokes.reduce((n, s) => n + s.samples.length, 0);
  const duration = sampleOrientations(drag).times.at(-1) ?? 0;
  const strokes = drag.strokes.length;
  element("recording-summary").textContent =
    `${strokes} stroke${strokes === 1 ? "" : "s"}, ${samples} samples, ${duration.toFixed(2)} s of motion.`;
}
