// @ts-check
// The models view: the caller's uploaded models with what the service found in them, a
// preview of the chosen one that the arcball turns, and delete (refused while a job holds
// it). Uploads stay where they were: a file dropped anywhere on the page.

import {
  IDENTITY,
  quaternionConjugate,
  quaternionMultiply,
  quaternionNormalize,
  strokeRotation,
} from "./arcball.js";
import { clearError, element, showError } from "./dom.js";
import { count, row } from "./format.js";
import { ScenePreview } from "./preview.js";
import { registerView } from "./router.js";
import * as service from "./service.js";

const canvas = /** @type {HTMLCanvasElement} */ (element("model-preview"));
/** @type {ScenePreview | null} */
let preview = null;
let orientation = IDENTITY.slice();
/** @type {{xy: number[], orientation: number[]} | null} */
let press = null;

function draw() {
  preview?.draw(orientation, canvas.width, canvas.height);
  canvas.dataset.orientation = JSON.stringify(orientation);
}

/** The rotation from the press to `xy`, in world space, applied to the pressed orientation. */
function turnTo(xy) {
  if (!press || !preview) return;
  const ball = { center: [canvas.width / 2, canvas.height / 2], radius: Math.min(canvas.width, canvas.height) / 2 };
  const inView = strokeRotation([press.xy, xy], { ...ball, mode: "shoemake" }).at(-1) ?? IDENTITY;
  const view = preview.viewOrientation;
  const world = quaternionMultiply(quaternionMultiply(view, inView), quaternionConjugate(view));
  orientation = quaternionNormalize(quaternionMultiply(world, press.orientation));
  draw();
}

/** @param {PointerEvent} event */
function canvasPoint(event) {
  const box = canvas.getBoundingClientRect();
  return [((event.clientX - box.left) / box.width) * canvas.width, ((event.clientY - box.top) / box.height) * canvas.height];
}

/** @param {any} asset */
async function choose(asset) {
  clearError();
  try {
    preview ??= new ScenePreview(canvas);
    preview.setMesh(await service.previewMesh(asset.scene));
    orientation = IDENTITY.slice();
    canvas.dataset.asset = asset.id;
    element("model-title").textContent = `Preview: ${asset.name}`;
    const size = asset.bounds.max.map((/** @type {number} */ high, /** @type {number} */ k) => (high - asset.bounds.min[k]).toPrecision(3));
    const findings = [...asset.warnings, ...asset.validation];
    element("model-details").textContent =
      `${asset.format}, ${count(asset.triangles)} triangles, ${size.join(" × ")} m, read ${asset.up_axis}-up. ` +
      (findings.length ? `Findings: ${findings.join("; ")}.` : "No findings.");
    draw();
  } catch (error) {
    showError(error);
  }
}

/** @param {any} asset */
async function remove(asset) {
  clearError();
  try {
    await service.deleteAsset(asset.id);
    if (canvas.dataset.asset === asset.id) {
      preview = null;
      delete canvas.dataset.asset;
      canvas.getContext("2d")?.clearRect(0, 0, canvas.width, canvas.height);
      element("model-title").textContent = "Preview";
      element("model-details").textContent = "";
    }
    await load();
  } catch (error) {
    showError(error);
  }
}

/**
 * @param {string} text
 * @param {string} label
 * @param {() => void} action
 */
function actionButton(text, label, action) {
  const b = document.createElement("button");
  b.textContent = text;
  b.setAttribute("aria-label", label);
  b.addEventListener("click", action);
  return b;
}

/** @param {any} asset */
function assetRow(asset) {
  const size = asset.bounds.max.map((/** @type {number} */ high, /** @type {number} */ k) => (high - asset.bounds.min[k]).toPrecision(3)).join(" × ");
  const notes = [...asset.warnings, ...asset.validation];
  const actions = document.createElement("span");
  actions.className = "buttons";
  actions.append(
    actionButton("Preview", `Preview ${asset.name}`, () => choose(asset)),
    actionButton("Delete", `Delete ${asset.name}`, () => remove(asset)),
  );
  const tr = row([asset.name, asset.format, count(asset.triangles), size, notes.length ? notes.join("; ") : "none", actions]);
  tr.dataset.asset = asset.id;
  return tr;
}

async function load() {
  try {
    const page = await service.listAssets();
    element("models-rows").replaceChildren(...page.items.map(assetRow));
    if (!page.items.length) element("models-rows").replaceChildren(row(["No models yet: drop a file on the page."]));
  } catch (error) {
    showError(error);
  }
}

export function installModels() {
  registerView("models", load);
  canvas.addEventListener("pointerdown", (event) => {
    canvas.setPointerCapture(event.pointerId);
    press = { xy: canvasPoint(event), orientation };
  });
  canvas.addEventListener("pointermove", (event) => press && turnTo(canvasPoint(event)));
  canvas.addEventListener("pointerup", () => (press = null));
  // The keyboard turns it too: the arrows, 10° a press about the view's axes.
  canvas.addEventListener("keydown", (event) => {
    const keys = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1] };
    const step = keys[/** @type {keyof typeof keys} */ (event.key)];
    if (!step || !preview) return;
    event.preventDefault();
    const c = [canvas.width / 2, canvas.height / 2];
    press = { xy: c, orientation };
    turnTo([c[0] + step[0] * canvas.height * 0.087, c[1] + step[1] * canvas.height * 0.087]);
    press = null;
  });
}

/** Show the models view's list again (after an upload from anywhere on the page). */
export const reloadModels = load;
