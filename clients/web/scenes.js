// @ts-check
// The scene menu — the shipped scenes, then the models the person uploaded — and uploads:
// a model file dropped on the canvas (or picked) goes to the service, and once it has been
// checked it is previewed and recorded on exactly as a shipped scene is.

import { clearError, element, input, progress, select, showError } from "./dom.js";
import { canvas, preview, recorder } from "./page.js";
import * as service from "./service.js";
import { requestDraw } from "./view.js";

/** @param {string} scene */
async function loadScene(scene) {
  clearError();
  try {
    preview.setMesh(await service.previewMesh(scene));
    canvas.dataset.scene = scene; // the preview shows this scene (and takes drags) from now on
  } catch (error) {
    showError(error);
  }
  requestDraw();
}

/** @param {{scene: string, name: string, triangles: number}} asset */
function assetOption(asset) {
  const option = new Option(asset.name, asset.scene);
  option.title = `${asset.name}: ${asset.triangles} triangles (${asset.scene})`;
  return option;
}

/** @param {any} asset an asset document; added to the menu (once) and chosen */
async function chooseAsset(asset) {
  const group = element("uploaded");
  const known = [...group.querySelectorAll("option")].find((o) => o.value === asset.scene);
  if (!known) group.append(assetOption(asset));
  group.hidden = false;
  select("scene").value = asset.scene;
  await loadScene(asset.scene);
}

function setUploadStatus(text = "", fraction = /** @type {number | null} */ (null)) {
  element("upload-status").textContent = text;
  const bar = progress("upload-progress");
  bar.hidden = fraction === null;
  if (fraction !== null) bar.value = fraction;
}

/** @type {() => void} */
let uploaded = () => {};

/** @param {File} file */
async function uploadModel(file) {
  const onDragView = document.body.dataset.view === "drag";
  if (onDragView && !recorder.isEmpty) {
    showError(new Error("Clear the recording before you load another model."));
    return;
  }
  clearError();
  setUploadStatus(`Uploading ${file.name}…`, 0);
  try {
    const asset = await service.uploadAsset(file, (fraction) =>
      setUploadStatus(fraction < 1 ? `Uploading ${file.name}…` : `Checking ${file.name}…`, fraction),
    );
    const notes = asset.warnings.length ? ` Notes: ${asset.warnings.join("; ")}.` : "";
    setUploadStatus(`${file.name}: ${asset.triangles} triangles.${notes}`);
    if (onDragView) await chooseAsset(asset);
    else {
      element("uploaded").append(assetOption(asset));
      element("uploaded").hidden = false;
      uploaded();
    }
  } catch (error) {
    setUploadStatus();
    showError(error);
  }
}

async function loadScenes() {
  try {
    const [scenes, assets] = await Promise.all([service.listScenes(), service.listAssets()]);
    const shipped = element("shipped");
    for (const scene of scenes) {
      const option = new Option(scene.name, scene.name);
      option.title = scene.description;
      shipped.append(option);
    }
    element("uploaded").append(...assets.items.map(assetOption));
    element("uploaded").hidden = assets.items.length === 0;
    const preferred = scenes.find((/** @type {{name: string}} */ s) => s.name === "gnomon") ?? scenes[0];
    if (!preferred) throw new Error("The service has no scenes to show.");
    select("scene").value = preferred.name;
    await loadScene(preferred.name);
  } catch (error) {
    showError(error);
  }
}

/** @param {DragEvent} event */
function dropped(event) {
  event.preventDefault();
  element("frame").classList.remove("dropping");
  document.body.classList.remove("dropping");
  const file = event.dataTransfer?.files[0];
  if (file) uploadModel(file);
}

/**
 * A model file may be dropped anywhere on the page: on the drag view it becomes the scene,
 * elsewhere it joins the models (`onUploaded` is then called).
 * @param {() => void} onUploaded
 */
export function installScenes(onUploaded) {
  uploaded = onUploaded;
  select("scene").addEventListener("change", () => loadScene(select("scene").value));
  const picker = input("model-file");
  picker.addEventListener("change", () => {
    const file = picker.files?.[0];
    picker.value = "";
    if (file) uploadModel(file);
  });
  const frame = element("frame");
  document.addEventListener("dragover", (event) => {
    event.preventDefault(); // so that the browser lets it drop here
    frame.classList.add("dropping");
    document.body.classList.add("dropping");
  });
  document.addEventListener("dragleave", (event) => {
    if (event.relatedTarget) return; // still over the page
    frame.classList.remove("dropping");
    document.body.classList.remove("dropping");
  });
  document.addEventListener("drop", dropped);
  return loadScenes();
}
