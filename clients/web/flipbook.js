// @ts-check
// A job's frames as a flipbook (as they come, for a progressive job), and the links to what
// it made.

import { button, element, input, showError } from "./dom.js";

/** @type {ReturnType<typeof setInterval> | null} */
let timer = null;

export function stopFlipbook() {
  if (timer !== null) clearInterval(timer);
  timer = null;
}

/**
 * The flipbook's job and its frames' images; a progressive job's list grows and its drafts
 * give way to final frames while it plays.
 * @type {{jobId: string, frames: string[]} | null}
 */
let book = null;

/** @param {number} index */
function showFrame(index) {
  if (!book) return;
  /** @type {HTMLImageElement} */ (element("flip-image")).src = book.frames[index];
  input("flip-frame").value = String(index);
  element("flip-label").textContent = `frame ${index + 1} of ${book.frames.length}`;
}

/**
 * Show a job's frames so far (final or draft), playing; called again for the same job, it
 * updates the frames without starting over. Returns whether there was a frame to show.
 * @param {{id: string}} job
 * @param {{version?: string | null, links?: {png?: string}}[]} frames
 * @param {number} fps
 */
export function showFrames(job, frames, fps) {
  // The version in the address: a draft's image is not kept in place of the final one.
  const images = frames
    .filter((f) => f.links?.png)
    .map((f) => `${f.links?.png}?version=${f.version ?? "final"}`);
  if (!images.length) return false;
  for (const src of images) new Image().src = src; // preload the flipbook
  const slider = input("flip-frame");
  slider.max = String(images.length - 1);
  element("results").hidden = false;
  if (book && book.jobId === job.id) {
    book.frames = images;
    return true;
  }
  book = { jobId: job.id, frames: images };
  element("links").replaceChildren(); // until the job has made them
  let index = 0;
  const rate = Math.min(Math.max(fps || 24, 1), 60);
  const play = () => {
    stopFlipbook();
    timer = setInterval(() => {
      if (!book) return;
      index = (index + 1) % book.frames.length;
      showFrame(index);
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
    showFrame(index);
  };
  showFrame(0);
  play();
  return true;
}

/**
 * A finished job's frames, and the links to what it made.
 * @param {{id: string, links: Record<string, string>}} job
 * @param {{version?: string | null, links?: {png?: string}}[]} frames
 * @param {number} fps
 * @param {boolean} compared whether the job rendered the drag under every mapping too
 */
export function showResults(job, frames, fps, compared) {
  if (!showFrames(job, frames, fps)) {
    showError(new Error(`Job ${job.id} finished without frames to show.`));
    return;
  }
  const links = [
    ["USD animation", job.links.animation],
    ["EXR frames (zip)", job.links.zip],
    ["Contact sheet", job.links.contact_sheet],
    ["Preview GIF", job.links.preview],
    ["Preview video (MP4)", job.links.video],
    ["Keyframes (JSON)", job.links.keyframes],
    ...(compared ? [["Every mapping side by side", `${job.links.self}/compare-modes.png`]] : []),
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
