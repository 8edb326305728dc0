// @ts-check
// The new-render view: forms for a turntable, an orbit, a dataset and a batch. Each change
// asks the service for the price (frames, samples, against its limits) before anything is
// submitted; a refusal is shown in words next to the field it names, and what was typed
// stays (kept for the browser's session too).

import { clearError, element, input, select, showError } from "./dom.js";
import { count } from "./format.js";
import { ScenePreview } from "./preview.js";
import { go, registerView } from "./router.js";
import * as service from "./service.js";

const form = /** @type {HTMLFormElement} */ (element("render-form"));
const cameras = /** @type {HTMLCanvasElement} */ (element("form-cameras"));
const preview = new ScenePreview(cameras);
let previewScene = "";
const SAVED = "arcball-render-form";
/** @type {ReturnType<typeof setTimeout> | null} */
let pricing = null;
let asked = 0;

/** The field each request path names, for marking it (paths as the service gives them). */
const FIELDS = {
  scene: "form-scene",
  scenes: "form-scenes",
  "render.width": "form-size",
  "render.height": "form-size",
  "render.spp": "form-spp",
  renders: "form-spp-list",
  "turntable.frames": "form-frames",
  "turntable.axis": "form-axis",
  "turntable.degrees": "form-degrees",
  "orbit.views": "form-views",
  "orbit.seed": "form-seed",
  "orbit.elevation_deg": "form-elevation-low",
  "dataset.split": "form-split",
  "dataset.format": "form-nerfstudio",
};

const kind = () => select("form-kind").value;
const numbers = (/** @type {string} */ text) => text.split(",").map((t) => Number(t.trim()));

function renderSettings() {
  const [width, height] = select("form-size").value.split("x").map(Number);
  return { width, height, spp: Number(input("form-spp").value) };
}

function orbit() {
  return {
    pattern: select("form-pattern").value,
    views: Number(input("form-views").value),
    seed: Number(input("form-seed").value),
    elevation_deg: [Number(input("form-elevation-low").value), Number(input("form-elevation-high").value)],
  };
}

function dataset() {
  const held = Number(input("form-split").value);
  const formats = [["form-nerfstudio", "nerfstudio"], ["form-nerf-synthetic", "nerf-synthetic"], ["form-colmap", "colmap"]];
  return {
    format: formats.filter(([id]) => input(id).checked).map(([, name]) => name),
    depth: input("form-depth").checked,
    masks: input("form-masks").checked,
    normals: input("form-normals").checked,
    split: [1 - 2 * held, held, held],
  };
}

/** The request the form describes, and whether it is a batch. */
function described() {
  const turntable = { frames: Number(input("form-frames").value), axis: numbers(input("form-axis").value), degrees: Number(input("form-degrees").value) };
  if (kind() === "batch") {
    const chosen = [...select("form-scenes").selectedOptions].map((o) => o.value);
    const assets = chosen.filter((s) => s.startsWith("asset:")).map((s) => s.slice(6));
    const spps = [Number(input("form-spp").value), ...(input("form-spp-list").value.trim() ? numbers(input("form-spp-list").value) : [])];
    const renders = spps.map((spp) => ({ ...renderSettings(), spp }));
    const which = assets.length && assets.length === chosen.length ? { assets: { ids: assets } } : { scenes: chosen };
    return { batch: true, body: { ...which, turntable, renders } };
  }
  const body = { scene: select("form-scene").value, render: renderSettings() };
  if (kind() === "turntable") return { batch: false, body: { ...body, turntable } };
  if (kind() === "orbit") return { batch: false, body: { ...body, orbit: orbit() } };
  return { batch: false, body: { ...body, orbit: orbit(), dataset: dataset() } };
}

function showKind() {
  const k = kind();
  const shown = { turntable: k === "turntable" || k === "batch", orbit: k === "orbit" || k === "dataset", dataset: k === "dataset", batch: k === "batch" };
  for (const [name, visible] of Object.entries(shown)) {
    for (const part of form.querySelectorAll(`.for-${name}`)) /** @type {HTMLElement} */ (part).hidden = !visible;
  }
  /** @type {HTMLElement} */ (select("form-scene").closest("label")).hidden = k === "batch";
  cameras.hidden = !shown.orbit;
}

/** @param {{path: string, message: string}[]} problems */
function showProblems(problems) {
  for (const marked of form.querySelectorAll("[aria-invalid]")) marked.removeAttribute("aria-invalid");
  element("form-problems").replaceChildren(
    ...problems.map(({ path, message }) => {
      const item = document.createElement("li");
      item.textContent = `${path}: ${message}`;
      const field = FIELDS[/** @type {keyof typeof FIELDS} */ (path.replace(/\[\d+\]/g, "").split(".").slice(0, 2).join("."))] ?? FIELDS[/** @type {keyof typeof FIELDS} */ (path.split(/[.[]/)[0])];
      if (field) element(field).setAttribute("aria-invalid", "true");
      return item;
    }),
  );
}

/** @param {any} price */
function showPrice(price, batch) {
  const jobs = batch ? `${price.jobs} jobs, ` : "";
  const limits = price.limits;
  element("form-price").textContent =
    `${jobs}${count(price.frames)} frames, ${count(price.pixel_samples)} pixel samples` +
    ` (limits: ${count(limits.max_frames)} frames and ${count(limits.max_budget)} pixel samples a job).`;
  form.dataset.priced = String(price.frames);
}

async function drawCameras(directions) {
  const scene = select("form-scene").value;
  if (scene !== previewScene) {
    preview.setMesh(await service.previewMesh(scene));
    previewScene = scene;
  }
  const { width, height } = cameras;
  preview.draw([1, 0, 0, 0], width, height);
  const { center, radius } = preview.modelSphere;
  const context = /** @type {CanvasRenderingContext2D} */ (cameras.getContext("2d"));
  const dots = directions
    .map((/** @type {number[]} */ d) => preview.project(d.map((c, k) => center[k] + 1.25 * radius * c), width, height))
    .filter((/** @type {any} */ p) => p !== null)
    .sort((/** @type {any} */ a, /** @type {any} */ b) => b.depth - a.depth);
  for (const dot of dots) {
    context.fillStyle = "rgba(255, 210, 80, 0.9)";
    context.beginPath();
    context.arc(dot.x, dot.y, 3, 0, 2 * Math.PI);
    context.fill();
  }
  cameras.dataset.cameras = String(directions.length);
}

async function price() {
  const mine = ++asked;
  const { batch, body } = described();
  sessionStorage.setItem(SAVED, JSON.stringify(saved()));
  try {
    const answer = await service.price(body, batch);
    if (mine !== asked) return; // a later change has asked again
    showProblems([]);
    showPrice(answer, batch);
    if (answer.directions) await drawCameras(answer.directions);
  } catch (error) {
    if (mine !== asked) return;
    delete form.dataset.priced;
    element("form-price").textContent = "";
    showProblems(error.errors?.length ? error.errors : [{ path: "request", message: error.message }]);
  }
}

function priceSoon() {
  if (pricing !== null) clearTimeout(pricing);
  pricing = setTimeout(() => {
    pricing = null;
    price();
  }, 250);
}

/** @param {SubmitEvent} event */
async function submit(event) {
  event.preventDefault();
  clearError();
  const { batch, body } = described();
  try {
    const made = batch ? await service.submitBatch(body) : await service.submitJob(body);
    go(batch ? "#/jobs" : `#/jobs/${made.id}`);
  } catch (error) {
    showError(error); // the form keeps what was typed
    if (error.errors?.length) showProblems(error.errors);
  }
}

/** The form's fields, by id, as typed. */
function saved() {
  const values = {};
  for (const field of form.querySelectorAll("input, select")) {
    const f = /** @type {HTMLInputElement | HTMLSelectElement} */ (field);
    if (f instanceof HTMLSelectElement && f.multiple) values[f.id] = [...f.selectedOptions].map((o) => o.value);
    else values[f.id] = f instanceof HTMLInputElement && f.type === "checkbox" ? f.checked : f.value;
  }
  return values;
}

/**
 * The scene menus' choices again, once their options were made anew.
 * @param {string} scene
 * @param {any} chosen
 */
function restoreChoices(scene, chosen) {
  if (scene) select("form-scene").value = scene;
  for (const option of select("form-scenes").options) option.selected = chosen.includes(option.value);
}

function restore() {
  const values = JSON.parse(sessionStorage.getItem(SAVED) ?? "{}");
  for (const [id, value] of Object.entries(values)) {
    const f = document.getElementById(id);
    if (f instanceof HTMLSelectElement && f.multiple && Array.isArray(value)) {
      for (const option of f.options) option.selected = value.includes(option.value);
    } else if (f instanceof HTMLInputElement && f.type === "checkbox") f.checked = Boolean(value);
    else if (f instanceof HTMLInputElement || f instanceof HTMLSelectElement) f.value = String(value);
  }
}

async function show() {
  clearError();
  try {
    const [scenes, assets] = await Promise.all([service.listScenes(), service.listAssets()]);
    const options = () => [
      ...scenes.map((/** @type {any} */ s) => new Option(s.name, s.name)),
      ...assets.items.map((/** @type {any} */ a) => new Option(`${a.name} (your model)`, a.scene)),
    ];
    const [scene, chosen] = [select("form-scene").value, saved()["form-scenes"]];
    select("form-scene").replaceChildren(...options());
    select("form-scenes").replaceChildren(...options());
    // What was typed in this browser session comes back once, when the page opens; after
    // that the form keeps its own values as views come and go.
    if (!form.dataset.ready) restore();
    else restoreChoices(scene, chosen);
    form.dataset.ready = "yes";
    showKind();
    await price();
  } catch (error) {
    showError(error);
  }
}

export function installForms() {
  registerView("new", show);
  form.addEventListener("input", () => {
    showKind();
    priceSoon();
  });
  form.addEventListener("submit", submit);
}
