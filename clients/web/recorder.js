// @ts-check
// Recording: pointer samples become a drag path (docs/conventions.md), stroke by stroke, and
// the orientation the object has now, computed from that same drag path with the functions the
// service's math mirrors, so the preview turns exactly as the render will.

import { IDENTITY, ballCoordinates, spinAfterRelease, strokeMotion } from "./arcball.js";

// Pixels to a thousandth, seconds to a tenth of a millisecond (what browsers' clocks give).
const round3 = (v) => Math.round(v * 1e3) / 1e3;
const round4 = (v) => Math.round(v * 1e4) / 1e4;

export class DragRecorder {
  constructor() {
    this.clear();
  }

  /** Forget the recording; the object goes back to its initial orientation. */
  clear() {
    /** @type {any} the drag path being recorded, as JSON */
    this.drag = null;
    this.origin = 0; // performance.now() of the first sample, in ms
    /** @type {any} the stroke under way, or null */
    this.stroke = null;
    this.orientation = IDENTITY.slice(); // world space, where the last stroke left the object
    this.pressOrientation = IDENTITY.slice();
    /** @type {import("./arcball.js").Spin | null} */
    this.spin = null;
    /** @type {any} the stroke under way: see strokeMotion (its points feed the feedback) */
    this.motion = null;
  }

  get isEmpty() {
    return this.drag === null || this.drag.strokes.length === 0;
  }

  get isDragging() {
    return this.stroke !== null;
  }

  /** Seconds since the recording began: non-decreasing, as a drag path requires. */
  #time(timeMs) {
    const strokes = this.drag.strokes;
    const last = strokes.length ? strokes[strokes.length - 1].samples.at(-1)[0] : 0;
    return Math.max(round4((timeMs - this.origin) / 1000), last);
  }

  /** The canvas point in the recording's pixels: same ball coordinates, even after a resize. */
  #toRecording(x, y, ball) {
    const recorded = this.drag.ball;
    if (recorded.radius === ball.radius && recorded.center.every((c, i) => c === ball.center[i])) {
      return [round3(x), round3(y)];
    }
    const [bx, by] = ballCoordinates([x, y], ball.center, ball.radius);
    return [round3(recorded.center[0] + recorded.radius * bx), round3(recorded.center[1] - recorded.radius * by)];
  }

  /**
   * A press starts a stroke (and the recording, if this is its first).
   * `view`: { viewport, ball, mode, viewOrientation } as the canvas is now;
   * `stroke`: { constraint, spin } for this stroke (spin: null or { deceleration_deg_s2 }).
   */
  press(x, y, timeMs, view, stroke) {
    if (this.drag === null) {
      this.drag = {
        viewport: { ...view.viewport },
        ball: { center: [...view.ball.center], radius: view.ball.radius },
        mode: view.mode,
        initial_orientation: this.orientation.slice(),
        view_orientation: view.viewOrientation.slice(),
        strokes: [],
      };
      this.origin = timeMs;
    }
    const t = this.#time(timeMs);
    if (this.spin) {
      this.orientation = this.spin.at(t); // the press catches a spinning object where it is
      this.spin = null;
    }
    this.pressOrientation = this.orientation;
    this.stroke = { constraint: stroke.constraint, samples: [[t, ...this.#toRecording(x, y, view.ball)]] };
    if (stroke.spin) this.stroke.spin = { ...stroke.spin };
    this.drag.strokes.push(this.stroke);
    this.#update();
  }

  move(x, y, timeMs, ball) {
    if (this.stroke === null) return;
    this.stroke.samples.push([this.#time(timeMs), ...this.#toRecording(x, y, ball)]);
    this.#update();
  }

  /** The release ends the stroke; with spin on, a moving release leaves the object turning. */
  release(x, y, timeMs, ball) {
    if (this.stroke === null) return;
    this.move(x, y, timeMs, ball);
    const samples = this.stroke.samples;
    const times = samples.map((s) => s[0]);
    const xy = samples.map((s) => [s[1], s[2]]);
    this.spin = spinAfterRelease(times, xy, this.motion.orientations, this.stroke.spin);
    this.stroke = null;
    this.motion = null;
  }

  #update() {
    this.motion = strokeMotion(this.drag, this.stroke, this.pressOrientation);
    this.orientation = this.motion.orientations.at(-1);
  }

  /** The object's world-space orientation at `timeMs` (performance.now() clock). */
  orientationAt(timeMs) {
    if (this.spin) return this.spin.at((timeMs - this.origin) / 1000);
    return this.orientation;
  }

  /** Whether the object is still turning on its own at `timeMs`. */
  spinningAt(timeMs) {
    return this.spin ? (timeMs - this.origin) / 1000 < this.spin.stopTime : false;
  }
}
