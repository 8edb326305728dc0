// @ts-check
// The recording's buttons: replay it over the preview, download it as JSON, clear it, and
// ask the service to analyse it.

import { updateRecordingControls } from "./controls.js";
import { button, clearError, element, select, showError } from "./dom.js";
import { recorder } from "./page.js";
import { replaying, startReplay, stopReplay } from "./replay.js";
import * as service from "./service.js";
import { requestDraw } from "./view.js";

function toggleReplay() {
  if (replaying()) {
    stopReplay();
  } else {
    startReplay(recorder.drag);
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
  stopReplay();
  updateRecordingControls();
  requestDraw();
}

/** The service's report on the recording (numbers and plots), shown below the view. */
async function analyse() {
  clearError();
  try {
    const page = await service.analysisReport(recorder.drag);
    /** @type {HTMLIFrameElement} */ (element("analysis-report")).srcdoc = page;
    element("analysis").hidden = false;
  } catch (error) {
    showError(error);
  }
}

export function installRecording() {
  button("replay").addEventListener("click", toggleReplay);
  button("download").addEventListener("click", download);
  button("clear").addEventListener("click", clear);
  button("analyse").addEventListener("click", analyse);
}
