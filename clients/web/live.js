// @ts-check
// The page's one stream of job changes (GET /v1/events), shared by every view that shows
// jobs: open while one of them listens, closed when none does, so a list of 200 jobs costs
// one connection.

import { showServiceState } from "./banner.js";
import { element } from "./dom.js";
import { followJobs } from "./service.js";

/** @type {Set<(job: any) => void>} */
const listeners = new Set();
/** @type {(() => void) | null} */
let stop = null;

/** @param {boolean | "stopping"} connected */
function showConnection(connected) {
  if (connected === "stopping") {
    showServiceState("The service is stopping: jobs carry on once it is back, and this page reconnects by itself.", null);
    element("service-state").dataset.status = "stopping";
  } else if (connected && element("service-state").dataset.status === "stopping") {
    element("service-state").hidden = true; // it is back
  }
  document.body.dataset.live = connected === true ? "on" : "off";
  element("jobs-live").textContent = connected === true ? "Live." : "Reconnecting…";
}

/**
 * Call `listener` with each job change until the returned function is called.
 * @param {(job: any) => void} listener
 */
export function listen(listener) {
  listeners.add(listener);
  stop ??= followJobs((job) => listeners.forEach((l) => l(job)), showConnection);
  return () => {
    listeners.delete(listener);
    if (listeners.size === 0 && stop) {
      stop();
      stop = null;
      delete document.body.dataset.live;
      element("jobs-live").textContent = "";
    }
  };
}
