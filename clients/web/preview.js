// @ts-check
// A flat-shaded preview of a scene on a 2D canvas, seen through the scene's own camera.
// The mesh comes from GET /v1/scenes/{name}/preview-mesh: world-space parts at rest, the model's
// parts turning about the world origin (as the USD animation's /World/Object does). No WebGL:
// headless browsers without a GPU draw this the same as any other.

import { cross, dot3, matrixFromQuaternion, norm3, quaternionConjugate, rotateVector } from "./arcball.js";

// Without a key light in the scene: light from above, left and in front of the camera (view
// space). A little ambient either way.
const DEFAULT_LIGHT = (() => {
  const l = [-0.45, 0.7, 0.55];
  const n = Math.hypot(...l);
  return l.map((c) => c / n);
})();
const AMBIENT = 0.22;
const BACKGROUND = "#20232a";

const toSRGB = (c) => {
  const v = Math.min(Math.max(c, 0), 1);
  return Math.round(255 * (v <= 0.0031308 ? 12.92 * v : 1.055 * v ** (1 / 2.4) - 0.055));
};

/** The part of a camera-space polygon in front of the plane z = zNear (Sutherland–Hodgman). */
function clipToNear(polygon, zNear) {
  const out = [];
  polygon.forEach((p, i) => {
    const q = polygon[(i + 1) % polygon.length];
    const pIn = p[2] <= zNear;
    if (pIn) out.push(p);
    if (pIn !== (q[2] <= zNear)) {
      const u = (zNear - p[2]) / (q[2] - p[2]);
      out.push([p[0] + u * (q[0] - p[0]), p[1] + u * (q[1] - p[1]), zNear]);
    }
  });
  return out;
}

function packPart(part) {
  const points = Float64Array.from(part.points);
  const triangles = Uint32Array.from(part.triangles);
  const count = triangles.length / 3;
  // Flat shading: each triangle takes the mean colour of its corners.
  const albedo = new Float64Array(count * 3);
  for (let t = 0; t < count; t++) {
    for (let k = 0; k < 3; k++) {
      const v = triangles[3 * t + k];
      for (let c = 0; c < 3; c++) albedo[3 * t + c] += part.colors[3 * v + c] / 3;
    }
  }
  return { moving: part.moving, points, triangles, albedo, count };
}

export class ScenePreview {
  /** @param {HTMLCanvasElement} canvas */
  constructor(canvas) {
    this.canvas = canvas;
    const context = canvas.getContext("2d");
    if (context === null) throw new Error("this browser draws no 2D canvas");
    this.context = context;
    this.mesh = null;
  }

  /** Use a preview mesh (the JSON of GET /v1/scenes/{name}/preview-mesh). */
  setMesh(mesh) {
    const camera = mesh.camera;
    const worldToCamera = quaternionConjugate(camera.orientation);
    this.mesh = {
      eye: camera.position,
      worldToCamera,
      // Shade as the scene's key light does, so light and dark sides match the render's.
      light: mesh.light_direction ? rotateVector(worldToCamera, mesh.light_direction) : DEFAULT_LIGHT,
      tanHalfFov: Math.tan((camera.fov_x_deg * Math.PI) / 360),
      near: camera.near,
      // The environment first: it is drawn under the model (a floor, not an occluder).
      parts: mesh.parts.map(packPart).sort((a, b) => Number(a.moving) - Number(b.moving)),
    };
  }

  /** The camera's rotation (camera-to-world), the view orientation a drag is seen through. */
  get viewOrientation() {
    return this.mesh ? quaternionConjugate(this.mesh.worldToCamera) : [1, 0, 0, 0];
  }

  /** The model's parts' centre and radius, world space, at rest (for drawing around it). */
  get modelSphere() {
    const moving = this.mesh?.parts.filter((p) => p.moving) ?? [];
    const points = moving.flatMap((p) => Array.from({ length: p.points.length / 3 }, (_, i) => [p.points[3 * i], p.points[3 * i + 1], p.points[3 * i + 2]]));
    if (!points.length) return { center: [0, 0, 0], radius: 1 };
    const center = [0, 1, 2].map((k) => (Math.min(...points.map((q) => q[k])) + Math.max(...points.map((q) => q[k]))) / 2);
    const radius = Math.max(...points.map((q) => norm3([q[0] - center[0], q[1] - center[1], q[2] - center[2]])));
    return { center, radius };
  }

  /**
   * Where a world-space point lands on a `width` × `height` drawing, and its distance in
   * front of the camera; null behind it.
   * @param {number[]} point
   */
  project(point, width, height) {
    if (!this.mesh) return null;
    const { eye, worldToCamera, tanHalfFov } = this.mesh;
    const c = rotateVector(worldToCamera, [point[0] - eye[0], point[1] - eye[1], point[2] - eye[2]]);
    if (c[2] >= 0) return null;
    const focal = width / 2 / tanHalfFov;
    return { x: width / 2 - (focal * c[0]) / c[2], y: height / 2 + (focal * c[1]) / c[2], depth: -c[2] };
  }

  /** Draw the scene with the model at `orientation` (world space, [w, x, y, z]). */
  draw(orientation, width, height) {
    const ctx = this.context;
    ctx.fillStyle = BACKGROUND;
    ctx.fillRect(0, 0, width, height);
    if (!this.mesh) return;
    const { eye, worldToCamera, tanHalfFov, near, light } = this.mesh;
    const focal = width / 2 / tanHalfFov;
    const model = matrixFromQuaternion(orientation);
    for (const group of [false, true]) {
      const faces = [];
      for (const part of this.mesh.parts.filter((p) => p.moving === group)) {
        this.#collect(part, part.moving ? model : null, { eye, worldToCamera, focal, near, light, width, height }, faces);
      }
      faces.sort((a, b) => a.depth - b.depth);
      for (const face of faces) {
        ctx.fillStyle = face.color;
        ctx.strokeStyle = face.color;
        ctx.beginPath();
        ctx.moveTo(face.xy[0], face.xy[1]);
        for (let i = 2; i < face.xy.length; i += 2) ctx.lineTo(face.xy[i], face.xy[i + 1]);
        ctx.closePath();
        ctx.fill();
        ctx.stroke(); // hides the hairline cracks antialiasing leaves between neighbours
      }
    }
  }

  #collect(part, model, view, faces) {
    const { eye, worldToCamera, focal, near, light, width, height } = view;
    const n = part.points.length / 3;
    const camera = new Float64Array(n * 3);
    for (let i = 0; i < n; i++) {
      let p = [part.points[3 * i], part.points[3 * i + 1], part.points[3 * i + 2]];
      if (model) {
        p = [
          model[0][0] * p[0] + model[0][1] * p[1] + model[0][2] * p[2],
          model[1][0] * p[0] + model[1][1] * p[1] + model[1][2] * p[2],
          model[2][0] * p[0] + model[2][1] * p[1] + model[2][2] * p[2],
        ];
      }
      const c = rotateVector(worldToCamera, [p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]]);
      camera.set(c, 3 * i);
    }
    const { triangles, albedo } = part;
    const corner = (v) => [camera[3 * v], camera[3 * v + 1], camera[3 * v + 2]];
    for (let t = 0; t < part.count; t++) {
      const [a, b, c] = [0, 1, 2].map((k) => corner(triangles[3 * t + k]));
      const normal = cross([b[0] - a[0], b[1] - a[1], b[2] - a[2]], [c[0] - a[0], c[1] - a[1], c[2] - a[2]]);
      if (dot3(normal, a) >= 0) continue; // seen from behind
      const polygon = clipToNear([a, b, c], -near);
      if (polygon.length < 3) continue;
      const lambert = Math.max(0, dot3(normal, light) / norm3(normal));
      const shade = AMBIENT + (1 - AMBIENT) * lambert;
      const xy = polygon.flatMap(([x, y, z]) => [width / 2 - (focal * x) / z, height / 2 + (focal * y) / z]);
      const rgb = [0, 1, 2].map((k) => toSRGB(albedo[3 * t + k] * shade));
      // Painted farthest first by each triangle's farthest corner: a decal (a die's pip) on a
      // large face is never farther than the face's own farthest corner, so it lands on top.
      const depth = Math.min(a[2], b[2], c[2]);
      faces.push({ depth, xy, color: `rgb(${rgb[0]},${rgb[1]},${rgb[2]})` });
    }
  }
}
