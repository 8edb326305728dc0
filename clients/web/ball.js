// @ts-check
// The ball (Shoemake, 1992, and its variants) as service/rotation/arcball.py maps it: screen
// points onto the ball, constrained to an axis or not, and the drag rotation between them.

import {
  IDENTITY, cross, dot3, norm3, quaternionFromVectors, quaternionMultiply, quaternionNormalize, rotateVector,
  scale3,
} from "./quaternion.js";

export const MODES = Object.freeze(["shoemake", "sphere", "bell", "holroyd"]);
export const CONSTRAINT_NAMES = Object.freeze([
  "view-x", "view-y", "view-z", "body-x", "body-y", "body-z", "nearest-view", "nearest-body",
]);
const TWICE_THE_ARC = new Set(["shoemake", "holroyd"]);

/**
 * Screen pixels (y down) to ball coordinates (y up, unit radius).
 * @param {number[]} point [x, y]
 * @param {number[]} center
 * @param {number} radius
 * @returns {number[]}
 */
export const ballCoordinates = ([x, y], center, radius) => [
  (x - center[0]) / radius,
  (center[1] - y) / radius,
];

/** Onto the unit sphere; points outside the circle go to the rim (z = 0). */
export function spherePoint([x, y]) {
  const r2 = x * x + y * y;
  const s = r2 > 1 ? 1 / Math.sqrt(r2) : 1;
  return [x * s, y * s, Math.sqrt(Math.max(1 - r2, 0))];
}

/** Onto Bell's surface: the sphere inside r² ≤ ½, the sheet z = 1/(2r) outside (not unit). */
export function bellPoint([x, y]) {
  const r2 = x * x + y * y;
  return [x, y, r2 > 0.5 ? 0.5 / Math.sqrt(r2) : Math.sqrt(Math.max(1 - r2, 0))];
}

/** A unit point on the ball for `mode`: the sphere, or Bell's sheet normalised. */
export function liftToBall(p, mode) {
  if (mode === "shoemake" || mode === "sphere") return spherePoint(p);
  if (mode === "bell" || mode === "holroyd") {
    const b = bellPoint(p);
    return scale3(b, 1 / norm3(b));
  }
  throw new RangeError(`unknown mode ${JSON.stringify(mode)}: use one of ${MODES.join(", ")}`);
}

/** Project a unit point onto the great circle perpendicular to a unit axis, front side. */
export function constrainToAxis(point, axis) {
  const d = dot3(point, axis);
  let onPlane = [point[0] - d * axis[0], point[1] - d * axis[1], point[2] - d * axis[2]];
  if (onPlane[2] < 0) onPlane = scale3(onPlane, -1);
  const n = norm3(onPlane);
  if (n >= 1e-12) return scale3(onPlane, 1 / n);
  // A point on the axis itself: the circle's point in the screen plane, or [1, 0, 0].
  const inScreen = [-axis[1], axis[0], 0];
  const m = norm3(inScreen);
  return m > 1e-12 ? scale3(inScreen, 1 / m) : [1, 0, 0];
}

/** Index of the axis whose constraint circle passes nearest `point` (ties to the first). */
export function nearestAxis(point, axes) {
  let best = 0;
  let bestDot = -Infinity;
  axes.forEach((axis, i) => {
    const d = dot3(constrainToAxis(point, axis), point);
    if (d > bestDot) [best, bestDot] = [i, d];
  });
  return best;
}

/** The view's own axes, x right, y up, z towards the viewer. */
export const VIEW_AXES = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];

/** The object's axes in view space: the columns of its rotation matrix. */
export const bodyAxes = (bodyOrientation) => VIEW_AXES.map((e) => rotateVector(bodyOrientation, e));

/**
 * A stroke's constraint resolved to one unit axis in view space (or null), fixed for the stroke.
 * `constraint`: null, an axis [ax, ay, az] in view space, or one of CONSTRAINT_NAMES.
 */
export function constraintAxis(constraint, pressPoint, bodyOrientation) {
  if (constraint === null || constraint === undefined) return null;
  if (typeof constraint === "string") {
    const named = { view: VIEW_AXES, body: bodyAxes(bodyOrientation) };
    const [kind, which] = constraint.split("-");
    if (kind === "nearest" && which in named) {
      const candidates = named[which];
      return candidates[nearestAxis(pressPoint, candidates)];
    }
    if (kind in named && ["x", "y", "z"].includes(which)) return named[kind]["xyz".indexOf(which)];
    throw new RangeError(`unknown constraint ${JSON.stringify(constraint)}`);
  }
  const n = norm3(constraint);
  if (constraint.length !== 3 || !Number.isFinite(n) || n === 0) {
    throw new RangeError("a constraint axis must be a non-zero finite 3-vector");
  }
  return scale3(constraint, 1 / n);
}

/** The drag rotation since the press at every sample, from unit points on the ball. */
export function dragRotation(points, mode) {
  if (TWICE_THE_ARC.has(mode)) {
    const p0 = points[0];
    return points.map((p) => quaternionNormalize([dot3(p0, p), ...cross(p0, p)]));
  }
  if (!MODES.includes(mode)) {
    throw new RangeError(`unknown mode ${JSON.stringify(mode)}: use one of ${MODES.join(", ")}`);
  }
  // Once the arc, between consecutive samples; the Python core takes the same products as a
  // parallel scan and normalises once at the end, as here.
  const out = [IDENTITY.slice()];
  let running = IDENTITY.slice();
  for (let i = 1; i < points.length; i++) {
    running = quaternionMultiply(quaternionFromVectors(points[i - 1], points[i]), running);
    out.push(quaternionNormalize(running));
  }
  return out;
}

/** The points on the ball a stroke's samples lift to, constrained if it is. */
export function strokePoints(xy, { center, radius, mode = "shoemake", constraint = null,
  bodyOrientation = IDENTITY }) {
  let points = xy.map((p) => liftToBall(ballCoordinates(p, center, radius), mode));
  const axis = constraintAxis(constraint, points[0], bodyOrientation);
  if (axis !== null) points = points.map((p) => constrainToAxis(p, axis));
  return { points, axis };
}

/** The drag rotation in view space at every sample of one stroke (press to release). */
export function strokeRotation(xy, options) {
  return dragRotation(strokePoints(xy, options).points, options.mode ?? "shoemake");
}

