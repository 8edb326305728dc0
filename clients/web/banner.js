// @ts-check
// The service's state in words, above every view: why it refuses new work now (429 with
// its Retry-After, 503 while it stops or is full, 507 when its store is full), or that it is
// stopping. It clears itself once the wait it gave is over.

import { element } from "./dom.js";
import { onRefusal } from "./service.js";

/** @type {ReturnType<typeof setTimeout> | null} */
let clearing = null;

const REASONS = {
  429: "Too many requests or over a quota",
  503: "The service cannot take this now (stopping, or full)",
  507: "The service's store is full",
};

/**
 * @param {string} text
 * @param {number | null} seconds how long it stands (null: until replaced)
 */
export function showServiceState(text, seconds) {
  const box = element("service-state");
  box.textContent = text;
  box.hidden = false;
  if (clearing !== null) clearTimeout(clearing);
  clearing = seconds === null ? null : setTimeout(() => (box.hidden = true), seconds * 1000);
}

export function installBanner() {
  onRefusal((error) => {
    const reason = REASONS[/** @type {keyof typeof REASONS} */ (error.status)] ?? "Refused";
    const wait = error.retryAfter ? ` Try again in ${error.retryAfter} s.` : "";
    element("service-state").dataset.status = String(error.status);
    showServiceState(`${reason}: ${error.message}.${wait}`, error.retryAfter ?? 30);
  });
}
