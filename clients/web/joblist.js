// @ts-check
// The jobs view: the caller's jobs (an admin's: everyone's), a page at a time, filtered by
// status, their bars moved by the page's one stream of changes; and the batches with their
// combined progress.

import { button, clearError, element, select, showError } from "./dom.js";
import { age, bar, count, link, row } from "./format.js";
import { listen } from "./live.js";
import { registerView } from "./router.js";
import * as service from "./service.js";

let offset = 0;
let total = 0;
/** @type {(() => void) | null} */
let stopListening = null;
/** @type {ReturnType<typeof setTimeout> | null} */
let reloading = null;
/** Reads of the list begun, and of them still unanswered. */
let reads = 0;
let reading = 0;
/** @type {Map<string, any>} the stream's changes that came during a read, by job id */
const arrived = new Map();

/** @param {any} job */
function thumbnail(job) {
  if (job.frames_done === 0 && job.status !== "succeeded") return "";
  const image = document.createElement("img");
  image.src = `v1/jobs/${job.id}/frames/0/thumb.png`;
  image.alt = `first frame of job ${job.id.slice(0, 8)}`;
  image.loading = "lazy";
  image.className = "thumb";
  image.onerror = () => image.remove(); // a job whose first frame is not there (yet)
  return image;
}

/** @param {any} job */
function jobRow(job) {
  const tr = row([
    thumbnail(job),
    link(`#/jobs/${job.id}`, job.id.slice(0, 8)),
    job.kind,
    job.scene,
    job.status,
    bar(job.frames_done, job.frames_total, `frames of job ${job.id.slice(0, 8)}`),
    job.owner,
    String(job.priority),
    age(job.created_at),
  ]);
  tr.dataset.job = job.id;
  tr.dataset.updated = "0";
  update(tr, job);
  return tr;
}

/**
 * Show `job` in its row, unless the row already shows a later state of it: a list read
 * and the stream can each bring what the other brought first.
 * @param {HTMLTableRowElement} tr
 * @param {any} job a listed job or a stream's summary of one
 */
function update(tr, job) {
  const updated = Date.parse(job.updated_at);
  if (updated < Number(tr.dataset.updated)) return;
  tr.dataset.updated = String(updated);
  const hadFrames = tr.cells[0].childElementCount > 0;
  tr.dataset.status = job.status;
  tr.cells[4].textContent = job.status;
  const meter = /** @type {HTMLProgressElement} */ (tr.cells[5].firstElementChild);
  meter.max = Math.max(job.frames_total, 1);
  meter.value = job.frames_done;
  tr.cells[7].textContent = String(job.priority);
  if (!hadFrames && job.frames_done > 0) tr.cells[0].replaceChildren(thumbnail(job));
}

/** @param {string} id */
const shownRow = (id) =>
  /** @type {HTMLTableRowElement | null} */ (element("jobs-rows").querySelector(`tr[data-job="${id}"]`));

/**
 * A change from the stream, shown in its row; a job new to this page reloads it. While the
 * list is being read, changes wait for it, so the read cannot hide a later one.
 * @param {any} job
 */
function changed(job) {
  if (reading > 0) {
    arrived.set(job.id, job);
    return;
  }
  const tr = shownRow(job.id);
  if (tr) update(tr, job);
  else if (offset === 0) reloadSoon();
}

function reloadSoon() {
  if (reloading !== null) return;
  reloading = setTimeout(() => {
    reloading = null;
    loadJobs();
  }, 500);
}

/** Read the page of jobs again; a row already shown stays the same element, moved in place. */
async function loadJobs() {
  const read = ++reads;
  reading += 1;
  try {
    const limit = Number(select("jobs-per-page").value);
    const page = await service.listJobs({ status: select("jobs-status").value, limit, offset });
    if (read !== reads) return; // a later read (another filter, page or change) answers instead
    total = page.total;
    const rows = page.items.map((/** @type {any} */ job) => {
      const tr = shownRow(job.id);
      if (!tr) return jobRow(job);
      update(tr, job);
      return tr;
    });
    element("jobs-rows").replaceChildren(...rows);
    const last = Math.min(offset + page.items.length, total);
    element("jobs-page").textContent = total ? `${count(offset + 1)}–${count(last)} of ${count(total)}` : "No jobs yet.";
    button("jobs-previous").disabled = offset === 0;
    button("jobs-next").disabled = last >= total;
  } catch (error) {
    showError(error);
  } finally {
    reading -= 1;
    if (reading === 0) {
      const late = [...arrived.values()];
      arrived.clear();
      late.forEach(changed);
    }
  }
}

async function loadBatches() {
  try {
    const page = await service.listBatches();
    if (!page.items.length) {
      element("batches-rows").replaceChildren(row(["No batches yet."]));
      return;
    }
    element("batches-rows").replaceChildren(
      ...page.items.map((/** @type {any} */ batch) => {
        const tr = row([
          batch.id.slice(0, 8),
          String(batch.jobs),
          batch.status,
          bar(batch.frames_done, batch.frames_total, `frames of batch ${batch.id.slice(0, 8)}`),
          batch.created_at ? age(batch.created_at) : "",
        ]);
        tr.dataset.batch = batch.id;
        return tr;
      }),
    );
  } catch (error) {
    showError(error);
  }
}

function show() {
  clearError();
  stopListening ??= listen(changed);
  loadJobs();
  loadBatches();
}

/** Stop following when another view is shown. */
function hidden() {
  stopListening?.();
  stopListening = null;
}

export function installJobList() {
  registerView("jobs", show, hidden);
  for (const id of ["jobs-status", "jobs-per-page"]) {
    select(id).addEventListener("change", () => {
      offset = 0;
      loadJobs();
    });
  }
  const perPage = () => Number(select("jobs-per-page").value);
  button("jobs-previous").addEventListener("click", () => {
    offset = Math.max(0, offset - perPage());
    loadJobs();
  });
  button("jobs-next").addEventListener("click", () => {
    offset += perPage();
    loadJobs();
  });
}
