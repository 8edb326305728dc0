// @ts-check
// The arcball (Shoemake, 1992) exactly as the Python core computes it (service/rotation and
// service/motion/orientations.py), so that what the page shows while a person drags is what the
// service renders. Quaternions are [w, x, y, z] and rotate column vectors (docs/conventions.md).
// Pure functions over plain arrays; tests/js/arcball.test.mjs checks them against the vectors the
// Python suite also checks.

export * from "./quaternion.js";
export * from "./ball.js";
export * from "./motion.js";
