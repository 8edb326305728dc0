// @ts-check
// Which view the page shows, from its address: #/ (the drag), #/jobs, #/jobs/ID (one job),
// #/jobs/ID/frames/N (a frame inspected), #/models, #/new, #/account. Each view registers
// what it does when shown; the links in the nav say which one is current.

/** @type {Map<string, {show: (params: string[]) => void, hide?: () => void}>} */
const views = new Map();
let current = "";

const ROUTES = [
  { pattern: /^#\/jobs\/([0-9a-f]+)\/frames\/(\d+)$/, view: "viewer" },
  { pattern: /^#\/jobs\/([0-9a-f]+)$/, view: "job" },
  { pattern: /^#\/jobs$/, view: "jobs" },
  { pattern: /^#\/models$/, view: "models" },
  { pattern: /^#\/new$/, view: "new" },
  { pattern: /^#\/account$/, view: "account" },
];

/**
 * @param {string} name
 * @param {(params: string[]) => void} show called each time the view is shown
 * @param {() => void} [hide] called when another view takes its place
 */
export function registerView(name, show, hide) {
  views.set(name, { show, hide });
}

/** @param {string} hash */
function route(hash) {
  for (const { pattern, view } of ROUTES) {
    const match = pattern.exec(hash);
    if (match) return { view, params: match.slice(1) };
  }
  return { view: "drag", params: [] };
}

function showCurrent() {
  const { view, params } = route(window.location.hash);
  for (const section of document.querySelectorAll(".view")) {
    /** @type {HTMLElement} */ (section).hidden = section.id !== `${view}-view`;
  }
  const top = view === "job" || view === "viewer" ? "jobs" : view;
  for (const link of document.querySelectorAll("nav a")) {
    if (/** @type {HTMLElement} */ (link).dataset.view === top) link.setAttribute("aria-current", "page");
    else link.removeAttribute("aria-current");
  }
  if (current !== view) views.get(current)?.hide?.();
  current = view;
  document.body.dataset.view = view;
  views.get(view)?.show(params);
}

/** @param {string} hash */
export function go(hash) {
  if (window.location.hash === hash) showCurrent();
  else window.location.hash = hash;
}

export function installRouter() {
  window.addEventListener("hashchange", showCurrent);
  showCurrent();
}
