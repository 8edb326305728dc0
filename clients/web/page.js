// @ts-check
// What the parts of the page share: the canvas, its preview, the recorder, and the state
// that outlives one event (the pointer held, the replay, the job under way).

import { element } from "./dom.js";
import { ScenePreview } from "./preview.js";
import { DragRecorder } from "./recorder.js";

export const canvas = /** @type {HTMLCanvasElement} */ (element("view"));
export const preview = new ScenePreview(canvas);
export const recorder = new DragRecorder();

/**
 * @typedef {object} Replay
 * @property {number} start performance.now() when it began, in ms
 * @property {{times: number[], orientations: number[][]}} motion
 * @property {number[][][]} samples each stroke's [t, x, y] from the replay's start
 */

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
  /** @type {Replay | null} */
  replay: null,
  /** @type {any} the job under way, as the service answered */
  job: null,
};
