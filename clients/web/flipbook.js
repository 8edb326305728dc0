// @ts-check
// A finished job's frames as a flipbook, and the links to what it made.

import { button, element, input, showError } from "./dom.js";

/** @type {ReturnType<typeof setInterval> | null} */
let timer = null;

export function stopFlipbook() {
  if (timer !== null) clearInterval(timer);
  timer = null;
}

/**
 * @param {{links: {png: string}}[]} frames
 * @param {number} index
 */
function showFrame(frames, index) {
  /** @type {HTMLImageElement} */ (element("flip-image")).src = frames[index].links.png;
  input("flip-frame").value = String(index);
  element("flip-label").textContent = `frame ${index + 1} of ${frames.length}`;
}

/**
 * @param {{id: string, links: Record<string, string>}} job
 * @param {{links?: {png?: string}}[]} frames
 * @param {number} fps
 */
export function showResults(job, frames, fps) {
  const rendered = /** @type {{links: {png: string}}[]} */ (frames.filter((f) => f.links?.png));
  if (!rendered.length) {
    showError(new Error(`Job ${job.id} finished without frames to show.`));
    return;
  }
  for (const frame of rendered) new Image().src = frame.links.png; // preload the flipbook
  const slider = input("flip-frame");
  slider.max = String(rendered.length - 1);
  let index = 0;
  const rate = Math.min(Math.max(fps || 24, 1), 60);
  const play = () => {
    stopFlipbook();
    timer = setInterval(() => {
      index = (index + 1) % rendered.length;
      showFrame(rendered, index);
    }, 1000 / rate);
    button("flip-play").textContent = "Pause";
  };
  button("flip-play").onclick = () => {
    if (timer !== null) {
      stopFlipbook();
      button("flip-play").textContent = "Play";
    } else play();
  };
  slider.oninput = () => {
    stopFlipbook();
    button("flip-play").textContent = "Play";
    index = Number(slider.value);
    showFrame(rendered, index);
  };
  showFrame(rendered, 0);
  play();
  const links = [
    ["USD animation", job.links.animation],
    ["EXR frames (zip)", job.links.zip],
    ["Contact sheet", job.links.contact_sheet],
    ["Preview GIF", job.links.preview],
    ["Keyframes (JSON)", job.links.keyframes],
  ];
  element("links").replaceChildren(
    ...links.map(([label, href]) => {
      const item = document.createElement("li");
      const link = document.createElement("a");
      link.href = href;
      link.textContent = label;
      item.append(link);
      return item;
    }),
  );
  element("results").hidden = false;
}
