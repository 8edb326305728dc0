// @ts-check
// The replay of the recording over the preview. Only this module changes it: the recording's
// button starts and stops it, a new press stops it, and the view ends it when it is over.

import { sampleOrientations } from "./arcball.js";

/**
 * @typedef {object} Replay
 * @property {number} start performance.now() when it began, in ms
 * @property {{times: number[], orientations: number[][]}} motion
 * @property {number[][][]} samples each stroke's [t, x, y] from the replay's start
 */

/** @type {Replay | null} */
let current = null;

/**
 * Replay a recorded drag path from now on.
 * @param {{strokes: {samples: number[][]}[]}} drag
 */
export function startReplay(drag) {
  const samples = drag.strokes.map((stroke) => stroke.samples);
  const first = samples[0][0][0];
  current = {
    start: performance.now(),
    motion: sampleOrientations(drag),
    samples: samples.map((stroke) => stroke.map(([t, x, y]) => [t - first, x, y])),
  };
}

export function stopReplay() {
  current = null;
}

/** @returns {Replay | null} the replay under way, if any */
export function replaying() {
  return current;
}
