// @ts-check
// Shoemake's feedback over the preview: the rim of the ball, the arcs of the constraint axes
// (the chosen one bright), and the arc of the current drag from the press point. Everything is
// drawn in the ball's own picture: a point (x, y, z) on the unit ball sits at
// (cx + R x, cy − R y) on the screen, as the arcball mapping reads it back.

import { constrainToAxis, cross, dot3, norm3 } from "./arcball.js";

const RIM = "rgba(255, 255, 255, 0.6)";
const ARC = "rgba(120, 190, 255, 0.8)";
const ARC_CHOSEN = "rgba(255, 210, 80, 0.95)";
const DRAG = "rgba(255, 120, 90, 0.95)";

const toScreen = (ball, p) => [ball.center[0] + ball.radius * p[0], ball.center[1] - ball.radius * p[1]];

/** Points of the front half (z ≥ 0) of the great circle perpendicular to `axis`. */
export function constraintArc(axis, steps = 96) {
  // Start where the circle meets the screen plane, so the front half is one unbroken run.
  const start = constrainToAxis([-axis[1], axis[0], 0], axis);
  const other = cross(axis, start);
  const sign = other[2] < 0 ? -1 : 1;
  // An axis along the view direction: its circle is the whole rim.
  const turn = Math.abs(other[2]) < 1e-9 ? 2 * Math.PI : Math.PI;
  const points = [];
  for (let i = 0; i <= steps; i++) {
    const angle = (turn * i) / steps;
    const p = [0, 1, 2].map((k) => Math.cos(angle) * start[k] + sign * Math.sin(angle) * other[k]);
    points.push(p);
  }
  return points;
}

/** Points along the great-circle arc from unit vector a to unit vector b. */
export function greatArc(a, b, steps = 48) {
  const angle = Math.acos(Math.min(Math.max(dot3(a, b), -1), 1));
  if (angle < 1e-9) return [a, b];
  const points = [];
  for (let i = 0; i <= steps; i++) {
    const u = i / steps;
    const s1 = Math.sin((1 - u) * angle) / Math.sin(angle);
    const s2 = Math.sin(u * angle) / Math.sin(angle);
    const p = [0, 1, 2].map((k) => s1 * a[k] + s2 * b[k]);
    const n = norm3(p);
    points.push(p.map((c) => c / n));
  }
  return points;
}

const HALO = "rgba(0, 0, 0, 0.45)";

/** A line with a dark halo under it, so it reads on a light floor and a dark sky alike. */
function polyline(ctx, ball, points) {
  ctx.beginPath();
  points.forEach((p, i) => {
    const [x, y] = toScreen(ball, p);
    if (i === 0) ctx.moveTo(x, y);
    else ctx.lineTo(x, y);
  });
  const { strokeStyle, lineWidth } = ctx;
  ctx.strokeStyle = HALO;
  ctx.lineWidth = lineWidth + 2;
  ctx.stroke();
  ctx.strokeStyle = strokeStyle;
  ctx.lineWidth = lineWidth;
  ctx.stroke();
}

function dot(ctx, ball, p, color) {
  const [x, y] = toScreen(ball, p);
  ctx.fillStyle = color;
  ctx.beginPath();
  ctx.arc(x, y, 4, 0, 2 * Math.PI);
  ctx.fill();
}

/**
 * Draw the feedback. `state`: { ball, axes (candidate constraint axes in view space, may be
 * empty), chosen (index into axes, or -1), press and current (unit points on the ball, or
 * null when not dragging), cursor ([x, y] during a replay, or null) }.
 */
export function drawFeedback(ctx, state) {
  const { ball, axes, chosen, press, current, cursor } = state;
  ctx.save();
  ctx.lineWidth = 1.5;
  ctx.strokeStyle = RIM;
  polyline(ctx, ball, constraintArc([0, 0, 1], 180)); // the rim: the circle about the view axis
  axes.forEach((axis, i) => {
    ctx.strokeStyle = i === chosen ? ARC_CHOSEN : ARC;
    ctx.lineWidth = i === chosen ? 2.5 : 1.5;
    polyline(ctx, ball, constraintArc(axis));
  });
  if (press && current) {
    ctx.strokeStyle = DRAG;
    ctx.lineWidth = 2.5;
    polyline(ctx, ball, greatArc(press, current));
    dot(ctx, ball, press, DRAG);
    dot(ctx, ball, current, "#fff");
  }
  if (cursor) {
    ctx.fillStyle = "rgba(255, 255, 255, 0.9)";
    ctx.beginPath();
    ctx.arc(cursor[0], cursor[1], 5, 0, 2 * Math.PI);
    ctx.fill();
  }
  ctx.restore();
}
