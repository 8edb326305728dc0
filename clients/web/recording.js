// @ts-check
// The recording's buttons: replay it over the preview, download it as JSON, clear it.

import { sampleOrientations } from "./arcball.js";
import { updateRecordingControls } from "./controls.js";
import { button, select } from "./dom.js";
import { recorder, state } from "./page.js";
import { requestDraw } from "./view.js";

function toggleReplay() {
  if (state.replay) {
    state.replay = null;
  } else {
    /** @type {number[][][]} */
    const samples = recorder.drag.strokes.map((/** @type {{samples: number[][]}} */ s) => s.samples);
    const first = samples[0][0][0];
    state.replay = {
      start: performance.now(),
      motion: sampleOrientations(recorder.drag),
      samples: samples.map((stroke) => stroke.map(([t, x, y]) => [t - first, x, y])),
    };
  }
  updateRecordingControls();
  requestDraw();
}

function download() {
  const blob = new Blob([JSON.stringify(recorder.drag, null, 1)], { type: "application/json" });
  const link = document.createElement("a");
  link.href = URL.createObjectURL(blob);
  link.download = `drag-${select("scene").value.replace(":", "-")}.json`;
  link.click();
  setTimeout(() => URL.revokeObjectURL(link.href), 1000);
}

function clear() {
  recorder.clear();
  state.replay = null;
  updateRecordingControls();
  requestDraw();
}

export function installRecording() {
  button("replay").addEventListener("click", toggleReplay);
  button("download").addEventListener("click", download);
  button("clear").addEventListener("click", clear);
}
