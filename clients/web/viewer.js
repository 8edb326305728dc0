// @ts-check
// The frame inspector: one layer of a frame's EXR at a time (RGB, alpha, depth in false
// colour with its range, normals, albedo, …), exposure and gamma, the values under the
// cursor (or the arrow keys' pixel), and A/B against another frame of this job or another.
// The numbers come from the service as float32 (GET …/frames/N/layers/NAME).

import { button, clearError, element, input, select, showError } from "./dom.js";
import { registerView } from "./router.js";
import * as service from "./service.js";

/** @typedef {{width: number, height: number, channels: string[], range: number[], values: Float32Array}} Layer */

/** @type {{job: string, index: number, layers: any[], noise: number | null} | null} */
let frame = null;
/** @type {{label: string, job: string, index: number} | null} the frame compared with */
let other = null;
let showingOther = false;
/** @type {Map<string, Promise<Layer>>} */
const cache = new Map();
/** @type {Layer | null} */
let shownLayer = null;
let cursor = [0, 0];

/** @param {string} href */
function layerAt(href) {
  if (!cache.has(href)) cache.set(href, service.frameLayer(href));
  return /** @type {Promise<Layer>} */ (cache.get(href));
}

/** The choice in the menu: a layer's name, or `alpha` (the A of rgba). */
function choice() {
  const value = select("viewer-layer").value || "rgba";
  return value === "alpha" ? { layer: "rgba", channel: 3 } : { layer: value, channel: -1 };
}

/** A colour map for depth: dark blue near, through green, to yellow far (viridis-like). */
function falseColour(u) {
  const stops = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  const x = Math.min(Math.max(u, 0), 1) * (stops.length - 1);
  const i = Math.min(Math.floor(x), stops.length - 2);
  const f = x - i;
  return stops[i].map((c, k) => Math.round(c + f * (stops[i + 1][k] - c)));
}

/**
 * The 8-bit colour of pixel `p` of `layer` as shown.
 * @param {Layer} layer
 * @param {number} p
 * @param {{layer: string, channel: number}} what
 * @param {number[]} span the least and greatest non-zero value, for false colour
 */
function colour(layer, p, what, span) {
  const n = layer.channels.length;
  const v = layer.values.subarray(p * n, p * n + n);
  const gain = 2 ** Number(input("viewer-exposure").value);
  const gamma = Number(input("viewer-gamma").value);
  const tone = (/** @type {number} */ c) => Math.round(255 * Math.min(Math.max(c * gain, 0), 1) ** (1 / gamma));
  if (what.channel >= 0) return [tone(v[what.channel]), tone(v[what.channel]), tone(v[what.channel])];
  if (what.layer === "depth") {
    return v[0] > 0 ? falseColour((v[0] - span[0]) / (span[1] - span[0] || 1)) : [0, 0, 0];
  }
  if (what.layer === "normal") return [0, 1, 2].map((k) => Math.round(127.5 * (v[k] + 1) * (v[0] || v[1] || v[2] ? 1 : 0)));
  if (what.layer === "instance") return v[0] ? [(v[0] * 97) % 256, (v[0] * 57) % 256, (v[0] * 193) % 256] : [0, 0, 0];
  if (n >= 3 && what.layer !== "position") return [tone(v[0]), tone(v[1]), tone(v[2])];
  return [0, 1, 2].map((k) => Math.round((255 * (v[Math.min(k, n - 1)] - span[0])) / (span[1] - span[0] || 1)));
}

/** @param {Layer} layer */
function nonZeroSpan(layer) {
  let low = Infinity;
  let high = -Infinity;
  for (const v of layer.values) {
    if (v !== 0 && Number.isFinite(v)) {
      low = Math.min(low, v);
      high = Math.max(high, v);
    }
  }
  return Number.isFinite(low) ? [low, high] : [0, 1];
}

/** @param {Layer} layer */
function draw(layer) {
  const canvas = /** @type {HTMLCanvasElement} */ (element("viewer-canvas"));
  canvas.width = layer.width;
  canvas.height = layer.height;
  canvas.style.width = `${Math.min(560, layer.width * Math.max(1, Math.floor(560 / layer.width)))}px`;
  const context = canvas.getContext("2d");
  if (!context) return;
  const image = context.createImageData(layer.width, layer.height);
  const what = choice();
  const span = what.layer === "depth" ? nonZeroSpan(layer) : layer.range;
  for (let p = 0; p < layer.width * layer.height; p++) {
    const [r, g, b] = colour(layer, p, what, span);
    image.data.set([r, g, b, 255], 4 * p);
  }
  context.putImageData(image, 0, 0);
  const [low, high] = what.layer === "depth" ? span : layer.range;
  const unit = what.layer === "depth" ? " m (false colour, near to far; black: nothing)" : "";
  const noise = frame && frame.noise !== null && frame.noise !== undefined ? `; estimated noise ${frame.noise.toPrecision(3)}` : "";
  const which = showingOther && other ? `B: ${other.label}` : "A: this frame";
  element("viewer-range").textContent = `${which}. ${layer.channels.join(", ")} from ${low.toPrecision(6)} to ${high.toPrecision(6)}${unit}${noise}.`;
  readPixel();
}

function readPixel() {
  const layer = shownLayer;
  if (!layer) return;
  const [x, y] = cursor;
  const n = layer.channels.length;
  const p = y * layer.width + x;
  const values = layer.channels.map((name, k) => `${name} = ${layer.values[p * n + k].toPrecision(7)}`);
  element("viewer-pixel").textContent = `pixel (${x}, ${y}): ${values.join(", ")}`;
}

async function redraw() {
  if (!frame) return;
  const source = showingOther && other ? other : frame;
  const { layer } = choice();
  try {
    shownLayer = await layerAt(`/v1/jobs/${source.job}/frames/${source.index}/layers/${layer}`);
    draw(shownLayer);
  } catch (error) {
    showError(error);
  }
}

/** @param {string[]} params */
async function show([job, index]) {
  clearError();
  showingOther = false;
  other = null;
  element("viewer-title").textContent = `Job ${job.slice(0, 8)}, frame ${index}`;
  try {
    const listed = await service.frameLayers(job, Number(index));
    frame = { job, index: Number(index), layers: listed.layers, noise: listed.noise };
    const options = [];
    for (const layer of listed.layers) {
      options.push(new Option(layer.name === "rgba" ? "RGB" : layer.name, layer.name));
      if (layer.name === "rgba") options.push(new Option("alpha", "alpha"));
    }
    select("viewer-layer").replaceChildren(...options);
    cursor = [0, 0];
    await redraw();
  } catch (error) {
    frame = null;
    showError(error);
  }
}

/** @param {MouseEvent} event */
function pointed(event) {
  if (!shownLayer) return;
  const canvas = /** @type {HTMLCanvasElement} */ (event.currentTarget);
  const box = canvas.getBoundingClientRect();
  const x = Math.floor(((event.clientX - box.left) / box.width) * shownLayer.width);
  const y = Math.floor(((event.clientY - box.top) / box.height) * shownLayer.height);
  cursor = [Math.min(Math.max(x, 0), shownLayer.width - 1), Math.min(Math.max(y, 0), shownLayer.height - 1)];
  readPixel();
}

const STEPS = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1] };

/** @param {KeyboardEvent} event */
function stepped(event) {
  const step = STEPS[/** @type {keyof typeof STEPS} */ (event.key)];
  if (!step || !shownLayer) return;
  event.preventDefault();
  cursor = [
    Math.min(Math.max(cursor[0] + step[0], 0), shownLayer.width - 1),
    Math.min(Math.max(cursor[1] + step[1], 0), shownLayer.height - 1),
  ];
  readPixel();
}

function compare() {
  if (!frame) return;
  const typed = input("viewer-other").value.trim();
  const match = /^(?:([0-9a-f]{8,64})\/)?(\d+)$/.exec(typed);
  if (!match) {
    showError(new Error("Compare with: give a frame number of this job, or JOB_ID/FRAME."));
    return;
  }
  const job = match[1] ?? frame.job;
  other = { label: `job ${job.slice(0, 8)}, frame ${match[2]}`, job, index: Number(match[2]) };
  showingOther = !showingOther;
  button("viewer-compare").setAttribute("aria-pressed", String(showingOther));
  redraw();
}

export function installViewer() {
  registerView("viewer", show);
  for (const id of ["viewer-layer", "viewer-exposure", "viewer-gamma"]) {
    element(id).addEventListener("input", () => (id === "viewer-layer" ? redraw() : shownLayer && draw(shownLayer)));
  }
  const canvas = element("viewer-canvas");
  canvas.addEventListener("mousemove", pointed);
  canvas.addEventListener("keydown", stepped);
  button("viewer-compare").addEventListener("click", compare);
}
