// @ts-check
// A whole drag path as service/motion/orientations.py samples it: strokes chained, a spin
// after a flick's release, and the orientation at any time.

import { dragRotation, strokePoints } from "./ball.js";
import {
  IDENTITY, axisAngleFromQuaternion, makeSignContinuous, quaternionConjugate, quaternionFromAxisAngle,
  quaternionMultiply, quaternionNormalize, slerp,
} from "./quaternion.js";

// A stroke released more than this long after its last motion does not spin.
export const RELEASE_WINDOW_S = 0.1;
// The release velocity is measured over this much of the stroke's end.
export const VELOCITY_WINDOW_S = 0.05;
export const DEFAULT_TOLERANCE = (0.05 * Math.PI) / 180;

/** Turning at `speed` rad/s about a world `axis` from `start`, slowing to rest. */
export class Spin {
  /**
   * @param {number} startTime seconds
   * @param {number[]} start the orientation at startTime, [w, x, y, z]
   * @param {number[]} axis unit vector, world space
   * @param {number} speed rad/s at startTime
   * @param {number} deceleration rad/s²
   */
  constructor(startTime, start, axis, speed, deceleration) {
    this.startTime = startTime;
    this.start = start;
    this.axis = axis;
    this.speed = speed;
    this.deceleration = deceleration;
  }

  get stopTime() {
    return this.startTime + this.speed / this.deceleration;
  }

  at(t) {
    const elapsed = Math.min(Math.max(t - this.startTime, 0), this.speed / this.deceleration);
    const angle = this.speed * elapsed - 0.5 * this.deceleration * elapsed ** 2;
    return quaternionMultiply(quaternionFromAxisAngle(this.axis, angle), this.start);
  }

  /** Times fine enough that slerp between them stays within `tolerance` of the spin. */
  sampleTimes(until, tolerance) {
    const end = Math.min(until, this.stopTime);
    const step = Math.sqrt((8 * 0.1 * tolerance) / this.deceleration);
    const count = Math.max(Math.ceil((end - this.startTime) / step), 1);
    // numpy's linspace: start + i·(end − start)/count, the last exactly `end`.
    const delta = (end - this.startTime) / count;
    return Array.from({ length: count }, (_, i) =>
      i + 1 === count ? end : this.startTime + (i + 1) * delta);
  }
}

/**
 * The spin a stroke leaves behind, or null when it has none or was released at rest.
 * `times`, `xy` and `orientations` (world space) are the stroke's samples.
 * @returns {Spin | null}
 */
export function spinAfterRelease(times, xy, orientations, spin) {
  if (!spin || times.length < 2) return null;
  let last = -1;
  for (let i = 1; i < xy.length; i++) {
    if (xy[i][0] !== xy[i - 1][0] || xy[i][1] !== xy[i - 1][1]) last = i;
  }
  if (last < 0 || times[times.length - 1] - times[last] > RELEASE_WINDOW_S) return null;
  const earlier = [];
  for (let j = 0; j < last; j++) if (times[j] < times[last] - 1e-9) earlier.push(j);
  if (!earlier.length) return null;
  const inWindow = earlier.filter((j) => times[j] >= times[last] - VELOCITY_WINDOW_S);
  const first = inWindow.length ? inWindow[0] : earlier[earlier.length - 1];
  const step = quaternionMultiply(orientations[last], quaternionConjugate(orientations[first]));
  const { axis, angle } = axisAngleFromQuaternion(step);
  const speed = angle / (times[last] - times[first]);
  if (!(speed > 0)) return null;
  const deceleration = ((spin.deceleration_deg_s2 ?? 720) * Math.PI) / 180;
  return new Spin(times[times.length - 1], orientations[orientations.length - 1], axis, speed,
    deceleration);
}

/** The drag path's ball: given, or the viewport's centre and min(w, h) / 2. */
export function resolvedBall(drag) {
  if (drag.ball) return drag.ball;
  const { width, height } = drag.viewport;
  return { center: [width / 2, height / 2], radius: Math.min(width, height) / 2 };
}

/**
 * One stroke's motion from `orientation` at the press: { orientations (world space, one per
 * sample), points (on the ball, constrained), axis (the constraint's, view space, or null),
 * bodyInView (the object's orientation in view space at the press) }.
 */
export function strokeMotion(drag, stroke, orientation) {
  const view = quaternionNormalize(drag.view_orientation ?? IDENTITY);
  const viewInverse = quaternionConjugate(view);
  const { center, radius } = resolvedBall(drag);
  const mode = drag.mode ?? "shoemake";
  const bodyInView = quaternionMultiply(viewInverse, orientation);
  const { points, axis } = strokePoints(stroke.samples.map((s) => [s[1], s[2]]), {
    center,
    radius,
    mode,
    constraint: stroke.constraint ?? null,
    bodyOrientation: bodyInView,
  });
  // q_world = c q_view c⁻¹, applied on top of the orientation at the press.
  const orientations = dragRotation(points, mode).map((q) =>
    quaternionMultiply(quaternionMultiply(quaternionMultiply(view, q), viewInverse), orientation));
  return { orientations, points, axis, bodyInView };
}

/**
 * World-space orientation at every instant a drag path tells of, as the service computes it:
 * { times (seconds from the first sample, strictly increasing), orientations (sign-continuous) }.
 */
export function sampleOrientations(drag, tolerance = DEFAULT_TOLERANCE) {
  let orientation = quaternionNormalize(drag.initial_orientation ?? IDENTITY);
  const times = [];
  const orientations = [];
  let spin = null;
  for (const stroke of drag.strokes ?? []) {
    const t = stroke.samples.map((s) => s[0]);
    if (spin !== null) {
      for (const ts of spin.sampleTimes(t[0], tolerance)) {
        times.push(ts);
        orientations.push(spin.at(ts));
      }
      orientation = spin.at(t[0]);
    }
    const q = strokeMotion(drag, stroke, orientation).orientations;
    times.push(...t);
    orientations.push(...q);
    orientation = q[q.length - 1];
    const xy = stroke.samples.map((s) => [s[1], s[2]]);
    spin = spinAfterRelease(t, xy, q, stroke.spin);
  }
  if (spin !== null) {
    for (const ts of spin.sampleTimes(Infinity, tolerance)) {
      times.push(ts);
      orientations.push(spin.at(ts));
    }
  }
  if (!times.length) return { times: [0], orientations: [orientation] };
  // At one instant the object has one orientation: samples sharing a time keep the last.
  const keptT = [];
  const keptQ = [];
  for (let i = 0; i < times.length; i++) {
    if (i + 1 < times.length && times[i + 1] === times[i]) continue;
    keptT.push(times[i] - times[0]);
    keptQ.push(orientations[i]);
  }
  return { times: keptT, orientations: makeSignContinuous(keptQ) };
}

/** The orientation at time t of sampled motion (slerp between samples, held at the ends). */
export function orientationAt(motion, t) {
  const { times, orientations } = motion;
  if (t <= times[0]) return orientations[0];
  if (t >= times[times.length - 1]) return orientations[orientations.length - 1];
  let lo = 0;
  let hi = times.length - 1;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (times[mid] <= t) lo = mid;
    else hi = mid;
  }
  return slerp(orientations[lo], orientations[hi], (t - times[lo]) / (times[hi] - times[lo]));
}
