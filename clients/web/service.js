// @ts-check
// The page's only way to the service: its public HTTP API, relative to the page's address.
// Every failure becomes a ServiceError whose message a person can read: the service's own
// problem+json detail where there is one, otherwise what went wrong on the way.

export class ServiceError extends Error {
  /**
   * @param {string} message
   * @param {{status?: number | null, errors?: {path: string, message: string}[], retryAfter?: number | null}} [details]
   */
  constructor(message, { status = null, errors = [], retryAfter = null } = {}) {
    super(message);
    this.name = "ServiceError";
    this.status = status;
    this.errors = errors;
    this.retryAfter = retryAfter;
  }
}

/** @type {((error: ServiceError) => void)[]} */
const refusalListeners = [];

/**
 * Be told of every refusal that says the service cannot take work now: 429 (a limit or a
 * quota, with Retry-After), 503 (stopping, or full) and 507 (no room left in the store).
 * @param {(error: ServiceError) => void} listener
 */
export function onRefusal(listener) {
  refusalListeners.push(listener);
}

/** Statuses that describe the service's state rather than the request. */
const REFUSALS = new Set([429, 503, 507]);

async function problemMessage(response, what) {
  let detail = `${response.status} ${response.statusText}`.trim();
  let errors = [];
  try {
    const body = await response.json();
    if (body && typeof body.detail === "string") detail = body.detail;
    if (body && Array.isArray(body.errors)) errors = body.errors;
  } catch {
    // Not JSON (a proxy's error page, say): the status line is all there is to tell.
  }
  const retry = Number(response.headers.get("Retry-After"));
  const retryAfter = Number.isFinite(retry) && retry > 0 ? retry : null;
  const error = new ServiceError(`${what}: ${detail}`, { status: response.status, errors, retryAfter });
  if (REFUSALS.has(response.status)) for (const listener of refusalListeners) listener(error);
  return error;
}

// A service run with --auth required answers 401 until the page has a session: the person
// is asked for a token once, the service keeps it in a cookie for the browser's session, and
// that cookie also carries the event stream and the frames. Changes made under the cookie
// say so with a header, which no other site's page may send.
const SESSION_HEADER = { "X-Arcball-Session": "1" };
/** @type {Promise<void> | null} */
let signingIn = null;

function signIn() {
  signingIn ??= (async () => {
    const token = window.prompt("This service needs a token (arcball-render token create NAME):");
    if (!token) throw new ServiceError("Signing in: no token was given", { status: 401 });
    const response = await fetch("v1/session", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ token: token.trim() }),
    });
    if (!response.ok) throw await problemMessage(response, "Signing in");
  })().finally(() => {
    signingIn = null;
  });
  return signingIn;
}

/**
 * The service's answer to a request, or a ServiceError saying `what` failed and why.
 * @param {string} path
 * @param {string} what
 * @param {RequestInit} options
 * @param {string} accept the media type asked for
 */
async function request(path, what, options, accept, signedIn = false) {
  let response;
  try {
    response = await fetch(path, {
      ...options,
      headers: {
        Accept: accept,
        ...SESSION_HEADER,
        ...(options.body ? { "Content-Type": "application/json" } : {}),
      },
    });
  } catch (error) {
    throw new ServiceError(`${what}: cannot reach the service (${error.message})`);
  }
  if (response.status === 401 && !signedIn) {
    await signIn();
    return request(path, what, options, accept, true);
  }
  if (!response.ok) throw await problemMessage(response, what);
  return response;
}

/** JSON from the service, or a ServiceError saying `what` failed and why. */
export async function requestJSON(path, what, options = {}) {
  return (await request(path, what, options, "application/json")).json();
}

/** The analysis of a drag path as one HTML page, its plots inline. */
export async function analysisReport(drag) {
  const options = { method: "POST", body: JSON.stringify(drag) };
  return (await request("v1/analysis/report", "Analysing the recording", options, "text/html")).text();
}

export const listScenes = () => requestJSON("v1/scenes", "Listing the scenes");

export const listPresets = () => requestJSON("v1/presets", "Listing the presets");
export const listAssets = () => requestJSON("v1/assets?limit=200", "Listing your models");

/** @param {string} id */
export const deleteAsset = (id) => request(`v1/assets/${id}`, "Deleting the model", { method: "DELETE" }, "application/json");

export const usage = () => requestJSON("v1/usage", "Reading your usage");

/** @param {string} token */
export async function openSession(token) {
  const options = { method: "POST", body: JSON.stringify({ token }) };
  return (await request("v1/session", "Signing in", options, "application/json", true)).json();
}

export const closeSession = () =>
  request("v1/session", "Signing out", { method: "DELETE" }, "application/json", true);

/**
 * A page of jobs, newest first.
 * @param {{status?: string, limit: number, offset: number}} query
 */
export function listJobs({ status = "", limit, offset }) {
  const params = new URLSearchParams({ limit: String(limit), offset: String(offset) });
  if (status) params.set("status", status);
  return requestJSON(`v1/jobs?${params}`, "Listing the jobs");
}

export const listBatches = () => requestJSON("v1/batches?limit=20", "Listing the batches");

/** @param {string} id */
export const retryJob = (id) => requestJSON(`v1/jobs/${id}/retry`, "Retrying the job", { method: "POST" });

/** @param {string} id */
export const deleteJob = (id) => request(`v1/jobs/${id}`, "Deleting the job", { method: "DELETE" }, "application/json");

/**
 * @param {string} id
 * @param {number} priority
 */
export const setPriority = (id, priority) =>
  requestJSON(`v1/jobs/${id}`, "Changing the priority", { method: "PATCH", body: JSON.stringify({ priority }) });

/** @param {string} id */
export const jobLog = async (id) => (await request(`v1/jobs/${id}/log`, "Reading the log", {}, "text/plain")).text();

/**
 * What the service would charge for a job (or, with `batch`, a batch), or its refusal.
 * @param {object} body
 * @param {boolean} batch
 */
export const price = (body, batch) =>
  requestJSON(batch ? "v1/batches/price" : "v1/jobs/price", "Pricing", { method: "POST", body: JSON.stringify(body) });

/** @param {object} body */
export const submitBatch = (body) =>
  requestJSON("v1/batches", "Submitting the batch", { method: "POST", body: JSON.stringify(body) });

/**
 * @param {string} job
 * @param {number} index
 */
export const frameLayers = (job, index) => requestJSON(`v1/jobs/${job}/frames/${index}/layers`, `Reading frame ${index}`);

/**
 * One layer of a frame as float32, with its shape and range.
 * @param {string} href
 */
export async function frameLayer(href) {
  const response = await request(href.replace(/^\//, ""), "Reading the layer", {}, "application/octet-stream");
  const header = (name) => response.headers.get(`X-Arcball-${name}`) ?? "";
  const [low, high] = header("Range").split(" ").map(Number);
  return {
    width: Number(header("Width")),
    height: Number(header("Height")),
    channels: header("Channels").split(","),
    range: [low, high],
    values: new Float32Array(await response.arrayBuffer()),
  };
}

/**
 * Follow every change to the caller's jobs on one stream: `onJob` gets each `job` event's
 * data; `onState` whether the stream is open, or "stopping" when the service says it stops.
 * Returns a function that stops following.
 * @param {(job: any) => void} onJob
 * @param {(connected: boolean | "stopping") => void} onState
 */
export function followJobs(onJob, onState) {
  const source = new EventSource("v1/events");
  source.addEventListener("job", (event) => onJob(JSON.parse(event.data)));
  source.addEventListener("shutdown", () => onState("stopping"));
  source.onopen = () => onState(true);
  source.onerror = () => onState(false);
  return () => source.close();
}

const ASSET = "asset:";

/** @param {string} scene a shipped scene's name, or asset:ID */
export const previewMesh = (scene) =>
  scene.startsWith(ASSET)
    ? requestJSON(`v1/assets/${scene.slice(ASSET.length)}/preview-mesh`, "Loading your model")
    : requestJSON(`v1/scenes/${encodeURIComponent(scene)}/preview-mesh`, `Loading scene ${scene}`);

/**
 * One request of an upload, with its progress (fetch reports none for what it sends).
 * @param {File} file
 * @param {(fraction: number) => void} onProgress
 * @returns {Promise<{status: number, statusText: string, body: any}>}
 */
function sendFile(file, onProgress) {
  return new Promise((resolve, reject) => {
    const request = new XMLHttpRequest();
    request.open("POST", `v1/assets?name=${encodeURIComponent(file.name)}`);
    request.setRequestHeader("Content-Type", "application/octet-stream");
    request.setRequestHeader("Accept", "application/json");
    request.setRequestHeader("X-Arcball-Session", "1");
    request.upload.onprogress = (event) => event.lengthComputable && onProgress(event.loaded / event.total);
    request.upload.onload = () => onProgress(1);
    request.onerror = () => reject(new ServiceError(`Uploading ${file.name}: cannot reach the service`));
    request.onload = () => {
      let body = null;
      try {
        body = JSON.parse(request.responseText);
      } catch {
        // Not JSON: the status line tells what there is to tell.
      }
      resolve({ status: request.status, statusText: request.statusText, body });
    };
    request.send(file);
  });
}

/**
 * Upload a model file; its asset document once the service has checked it.
 * @param {File} file
 * @param {(fraction: number) => void} onProgress from 0 to 1 as the bytes go
 */
export async function uploadAsset(file, onProgress) {
  let answer = await sendFile(file, onProgress);
  if (answer.status === 401) {
    await signIn();
    answer = await sendFile(file, onProgress);
  }
  if (answer.status >= 200 && answer.status < 300) return answer.body;
  const detail = typeof answer.body?.detail === "string" ? answer.body.detail : `${answer.status} ${answer.statusText}`;
  throw new ServiceError(`Uploading ${file.name}: ${detail}`, { status: answer.status, errors: answer.body?.errors ?? [] });
}

export const submitJob = (job) =>
  requestJSON("v1/jobs", "Submitting the render", { method: "POST", body: JSON.stringify(job) });

export const getJob = (id) => requestJSON(`v1/jobs/${id}`, "Reading the job");

export const cancelJob = (id) =>
  requestJSON(`v1/jobs/${id}/cancel`, "Cancelling the job", { method: "POST" });

export const jobFrames = (id) => requestJSON(`v1/jobs/${id}/frames`, "Listing the frames");

/**
 * Follow a job's Server-Sent Events. `handlers` has optional status, activity, progress,
 * frameError and shutdown (the service is stopping) callbacks, each given the event's data,
 * and lost(), called when the stream drops (the browser reconnects by itself, resuming with
 * Last-Event-ID). Returns a function that stops following.
 */
export function followJob(job, handlers) {
  const source = new EventSource(job.links.events);
  const on = (type, handler) =>
    handler && source.addEventListener(type, (event) => handler(JSON.parse(event.data)));
  on("status", handlers.status);
  on("activity", handlers.activity);
  on("progress", handlers.progress);
  on("draft", handlers.draft);
  on("frame-error", handlers.frameError);
  on("shutdown", handlers.shutdown);
  source.onerror = () => handlers.lost?.(source.readyState === EventSource.CLOSED);
  return () => source.close();
}
