// @ts-check
// What the parts of the page share: the canvas, its preview, the recorder, and the state
// that outlives one event. Each piece has one module that changes it: the size and the ball
// view.js, the pointer and the keys input.js, the job jobs.js (the replay is replay.js's).

import { element } from "./dom.js";
import { ScenePreview } from "./preview.js";
import { DragRecorder } from "./recorder.js";

export const canvas = /** @type {HTMLCanvasElement} */ (element("view"));
export const preview = new ScenePreview(canvas);
export const recorder = new DragRecorder();

export const state = {
  width: 0,
  height: 0,
  /** The ball, in CSS pixels, following the canvas. */
  ball: { center: [0, 0], radius: 1 },
  /** @type {number | null} */
  pointerId: null,
  /** @type {number[] | null} the pointer over the canvas, when not dragging */
  hover: null,
  modifiers: { shift: false, ctrl: false },
  /** @type {any} the job under way, as the service answered */
  job: null,
};
