// @ts-check
// Vectors and quaternions as service/rotation/quaternion.py computes them: [w, x, y, z],
// rotating column vectors (docs/conventions.md). Pure functions over plain arrays.

export const IDENTITY = Object.freeze([1, 0, 0, 0]);

export const dot3 = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
export const cross = (a, b) => [
  a[1] * b[2] - a[2] * b[1],
  a[2] * b[0] - a[0] * b[2],
  a[0] * b[1] - a[1] * b[0],
];
export const norm3 = (a) => Math.hypot(a[0], a[1], a[2]);
export const scale3 = (a, s) => [a[0] * s, a[1] * s, a[2] * s];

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

