// @ts-check
// The arcball (Shoemake, 1992) exactly as the Python core computes it (service/rotation and
// service/motion/orientations.py), so that what the page shows while a person drags is what the
// service renders. Quaternions are [w, x, y, z] and rotate column vectors (docs/conventions.md).
// Pure functions over plain arrays; tests/js/arcball.test.mjs checks them against the vectors the
// Python suite also checks.

export const IDENTITY = Object.freeze([1, 0, 0, 0]);
export const MODES = Object.freeze(["shoemake", "sphere", "bell", "holroyd"]);
export const CONSTRAINT_NAMES = Object.freeze([
  "view-x", "view-y", "view-z", "body-x", "body-y", "body-z", "nearest-view", "nearest-body",
]);
const TWICE_THE_ARC = new Set(["shoemake", "holroyd"]);

// A stroke released more than this long after its last motion does not spin.
export const RELEASE_WINDOW_S = 0.1;
// The release velocity is measured over this much of the stroke's end.
export const VELOCITY_WINDOW_S = 0.05;
export const DEFAULT_TOLERANCE = (0.05 * Math.PI) / 180;

// ---- vectors and quaternions ----

export const dot3 = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
export const cross = (a, b) => [
  a[1] * b[2] - a[2] * b[1],
  a[2] * b[0] - a[0] * b[2],
  a[0] * b[1] - a[1] * b[0],
];
export const norm3 = (a) => Math.hypot(a[0], a[1], a[2]);
const scale3 = (a, s) => [a[0] * s, a[1] * s, a[2] * s];

/** Hamilton product q1 q2: the rotation q2 followed by q1. */
export function quaternionMultiply(q1, q2) {
  const [s1, x1, y1, z1] = q1;
  const [s2, x2, y2, z2] = q2;
  return [
    s1 * s2 - (x1 * x2 + y1 * y2 + z1 * z2),
    s1 * x2 + s2 * x1 + (y1 * z2 - z1 * y2),
    s1 * y2 + s2 * y1 + (z1 * x2 - x1 * z2),
    s1 * z2 + s2 * z1 + (x1 * y2 - y1 * x2),
  ];
}

export const quaternionConjugate = (q) => [q[0], -q[1], -q[2], -q[3]];

export function quaternionNormalize(q) {
  const n = Math.hypot(q[0], q[1], q[2], q[3]);
  if (n === 0) throw new RangeError("cannot normalize a zero quaternion");
  return [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
}

/** (cos θ/2, sin θ/2 ê) for a rotation by `angle` radians about `axis` (any non-zero length). */
export function quaternionFromAxisAngle(axis, angle) {
  const n = norm3(axis);
  if (n === 0) throw new RangeError("a rotation axis must not be the zero vector");
  const s = Math.sin(0.5 * angle) / n;
  return [Math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s];
}

/** Unit axis and angle in [0, π]; the axis is [1, 0, 0] for the identity. */
export function axisAngleFromQuaternion(q) {
  const p = q[0] < 0 ? q.map((c) => -c) : q;
  const sinHalf = norm3([p[1], p[2], p[3]]);
  const angle = 2 * Math.atan2(sinHalf, p[0]);
  const axis = sinHalf > 0 ? [p[1] / sinHalf, p[2] / sinHalf, p[3] / sinHalf] : [1, 0, 0];
  return { axis, angle };
}

/** q v q⁻¹ for a unit quaternion and a 3-vector. */
export function rotateVector(q, v) {
  const u = [q[1], q[2], q[3]];
  const t = scale3(cross(u, v), 2);
  const c = cross(u, t);
  return [v[0] + q[0] * t[0] + c[0], v[1] + q[0] * t[1] + c[1], v[2] + q[0] * t[2] + c[2]];
}

/** The rotation matrix of a unit quaternion, as rows: M[i][j], p' = M p. */
export function matrixFromQuaternion(q) {
  const [w, x, y, z] = q;
  return [
    [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
  ];
}

/** The shortest rotation taking unit vector a to unit vector b (once the arc). */
export function quaternionFromVectors(a, b) {
  const q = [1 + dot3(a, b), ...cross(a, b)];
  const n = Math.hypot(q[0], q[1], q[2], q[3]);
  if (n >= 1e-12) return [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
  // Opposite vectors: a half turn about an axis perpendicular to a, found by crossing a with
  // the coordinate axis least aligned with it (as numpy's argmin, ties to the first).
  const magnitudes = a.map(Math.abs);
  const helper = [0, 0, 0];
  helper[magnitudes.indexOf(Math.min(...magnitudes))] = 1;
  const perpendicular = cross(a, helper);
  return [0, ...scale3(perpendicular, 1 / norm3(perpendicular))];
}

/** Great-circle interpolation from q1 (u = 0) to q2 (u = 1), the short way. */
export function slerp(q1, q2, u) {
  let d = q1[0] * q2[0] + q1[1] * q2[1] + q1[2] * q2[2] + q1[3] * q2[3];
  const b = d < 0 ? q2.map((c) => -c) : q2;
  d = Math.abs(d);
  if (d > 1 - 1e-12) return quaternionNormalize(q1.map((c, i) => c + u * (b[i] - c)));
  const theta = Math.acos(d);
  const s1 = Math.sin((1 - u) * theta) / Math.sin(theta);
  const s2 = Math.sin(u * theta) / Math.sin(theta);
  return q1.map((c, i) => s1 * c + s2 * b[i]);
}

/** Flip signs so that each q[i] · q[i-1] ≥ 0; the first is kept as given. */
export function makeSignContinuous(qs) {
  const out = qs.length ? [qs[0].slice()] : [];
  let sign = 1;
  for (let i = 1; i < qs.length; i++) {
    const d = qs[i].reduce((acc, c, k) => acc + c * qs[i - 1][k], 0);
    if (d < 0) sign = -sign;
    out.push(qs[i].map((c) => c * sign));
  }
  return out;
}

// ---- the ball ----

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

// ---- a whole drag path: strokes chained, spin after release ----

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
