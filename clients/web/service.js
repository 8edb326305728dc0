// The page's only way to the service: its public HTTP API, relative to the page's address.
// Every failure becomes a ServiceError whose message a person can read: the service's own
// problem+json detail where there is one, otherwise what went wrong on the way.

export class ServiceError extends Error {
  constructor(message, { status = null, errors = [] } = {}) {
    super(message);
    this.name = "ServiceError";
    this.status = status;
    this.errors = errors;
  }
}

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
  return new ServiceError(`${what}: ${detail}`, { status: response.status, errors });
}

// A service run with --auth required answers 401 until the page has a session: the person
// is asked for a token once, the service keeps it in a cookie for the browser's session, and
// that cookie also carries the event stream and the frames. Changes made under the cookie
// say so with a header, which no other site's page may send.
const SESSION_HEADER = { "X-Arcball-Session": "1" };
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

/** JSON from the service, or a ServiceError saying `what` failed and why. */
export async function requestJSON(path, what, options = {}, signedIn = false) {
  let response;
  try {
    response = await fetch(path, {
      ...options,
      headers: {
        Accept: "application/json",
        ...SESSION_HEADER,
        ...(options.body ? { "Content-Type": "application/json" } : {}),
      },
    });
  } catch (error) {
    throw new ServiceError(`${what}: cannot reach the service (${error.message})`);
  }
  if (response.status === 401 && !signedIn) {
    await signIn();
    return requestJSON(path, what, options, true);
  }
  if (!response.ok) throw await problemMessage(response, what);
  return response.json();
}

export const listScenes = () => requestJSON("v1/scenes", "Listing the scenes");

export const previewMesh = (scene) =>
  requestJSON(`v1/scenes/${encodeURIComponent(scene)}/preview-mesh`, `Loading scene ${scene}`);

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
  on("frame-error", handlers.frameError);
  on("shutdown", handlers.shutdown);
  source.onerror = () => handlers.lost?.(source.readyState === EventSource.CLOSED);
  return () => source.close();
}
