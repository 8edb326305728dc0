// The web page's arcball against the vectors the Python suite also checks
// (tests/vectors/arcball.json, written by tests/vectors/make_vectors.py): same inputs, same
// quaternions within the file's tolerance (1e-12). Run: node --test tests/js/
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { test } from "node:test";

import * as arcball from "../../clients/web/arcball.js";

const vectors = JSON.parse(
  readFileSync(new URL("../vectors/arcball.json", import.meta.url), "utf8"),
);
const TOLERANCE = vectors.tolerance;

function assertClose(actual, expected, where) {
  assert.equal(actual.length, expected.length, `${where}: length`);
  expected.forEach((value, i) => {
    if (Array.isArray(value)) return assertClose(actual[i], value, `${where}[${i}]`);
    const error = Math.abs(actual[i] - value);
    assert.ok(error <= TOLERANCE, `${where}[${i}]: ${actual[i]} differs from ${value} by ${error}`);
  });
}

test("the vectors cover every mode and constraint", () => {
  assert.ok(vectors.cases.length >= 200);
  assert.deepEqual(new Set(vectors.cases.map((c) => c.mode)), new Set(arcball.MODES));
  const named = new Set(vectors.cases.map((c) => c.constraint).filter((c) => typeof c === "string"));
  assert.deepEqual(named, new Set(arcball.CONSTRAINT_NAMES));
});

test("lifting onto the ball matches the core", () => {
  for (const lift of vectors.lifts) {
    const p = lift.xy.map((xy) => arcball.ballCoordinates(xy, [400, 300], 300));
    assertClose(p, lift.ball_coordinates, `${lift.mode} ball coordinates`);
    assertClose(p.map((q) => arcball.liftToBall(q, lift.mode)), lift.points, `${lift.mode} lift`);
  }
});

test("every stroke's drag rotation matches the core", () => {
  for (const c of vectors.cases) {
    const q = arcball.strokeRotation(c.xy, {
      center: c.ball.center,
      radius: c.ball.radius,
      mode: c.mode,
      constraint: c.constraint,
      bodyOrientation: c.body_orientation,
    });
    assertClose(q, c.drag_rotation, `${c.stroke}/${c.mode}/${JSON.stringify(c.constraint)}`);
  }
});

test("whole drag paths sample to the core's world-space motion", () => {
  assert.ok(vectors.drag_paths.some((d) => d.drag.view_orientation));
  assert.ok(vectors.drag_paths.some((d) => d.drag.strokes.some((s) => s.spin)));
  for (const d of vectors.drag_paths) {
    const motion = arcball.sampleOrientations(d.drag);
    assertClose(motion.times, d.times, `${d.name} times`);
    assertClose(motion.orientations, d.orientations, `${d.name} orientations`);
  }
});

test("orientationAt slerps between samples and holds at the ends", () => {
  const q1 = [1, 0, 0, 0];
  const q2 = arcball.quaternionFromAxisAngle([0, 0, 1], Math.PI / 2);
  const motion = { times: [0, 1], orientations: [q1, q2] };
  assertClose(arcball.orientationAt(motion, 0.5), arcball.quaternionFromAxisAngle([0, 0, 1], Math.PI / 4), "half");
  assertClose(arcball.orientationAt(motion, -1), q1, "before");
  assertClose(arcball.orientationAt(motion, 2), q2, "after");
});

test("bad input is refused with a reason", () => {
  assert.throws(() => arcball.liftToBall([0, 0], "trackball"), /unknown mode "trackball"/);
  assert.throws(() => arcball.constraintAxis("view-w", [0, 0, 1], arcball.IDENTITY), /unknown constraint/);
  assert.throws(() => arcball.constraintAxis([0, 0, 0], [0, 0, 1], arcball.IDENTITY), /non-zero/);
});
