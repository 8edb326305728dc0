// @ts-check
// The account view: sign in with a token (the service keeps a session cookie) and out, and
// what the caller uses against their quotas.

import { clearError, element, input, showError } from "./dom.js";
import { count, row } from "./format.js";
import { registerView } from "./router.js";
import * as service from "./service.js";

/** @param {number | null} quota */
const limit = (quota) => (quota === null ? "none" : count(quota));

const bytes = (/** @type {number} */ n) => `${(n / 2 ** 20).toFixed(1)} MiB`;

async function load() {
  try {
    const u = await service.usage();
    element("account-who").textContent = `Signed in as ${u.owner}.`;
    element("usage-rows").replaceChildren(
      row(["Jobs waiting", count(u.queued), limit(u.max_queued_per_owner)]),
      row(["Jobs running", count(u.running), limit(u.max_running_per_owner)]),
      row(["Frames asked for in 24 h", count(u.frames_last_24h), limit(u.max_frames_per_day)]),
      row(["Models", count(u.assets), limit(u.max_assets_per_owner)]),
      row(["Models' bytes", bytes(u.asset_bytes), u.max_asset_bytes_per_owner === null ? "none" : bytes(u.max_asset_bytes_per_owner)]),
      row(["Jobs' own files", bytes(u.job_file_bytes), "—"]),
      row(["The store, everyone's", bytes(u.store_bytes), u.max_store_bytes === null ? "none" : bytes(u.max_store_bytes)]),
    );
  } catch (error) {
    element("account-who").textContent = "Not signed in.";
    element("usage-rows").replaceChildren();
    showError(error);
  }
}

/** @param {SubmitEvent} event */
async function signIn(event) {
  event.preventDefault();
  clearError();
  try {
    await service.openSession(input("account-token").value.trim());
    input("account-token").value = "";
    await load();
  } catch (error) {
    showError(error);
  }
}

async function signOut() {
  clearError();
  try {
    await service.closeSession();
    element("account-who").textContent = "Signed out.";
    element("usage-rows").replaceChildren();
  } catch (error) {
    showError(error);
  }
}

export function installAccount() {
  registerView("account", load);
  element("sign-in-form").addEventListener("submit", signIn);
  element("account-sign-out").addEventListener("click", signOut);
}
