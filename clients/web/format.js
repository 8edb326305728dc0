// @ts-check
// Small words and elements the views share: ages, counts, links, table cells.

/** @param {string} iso a time the service gave */
export function age(iso) {
  const seconds = Math.max(0, (Date.now() - Date.parse(iso)) / 1000);
  if (seconds < 60) return `${Math.round(seconds)} s`;
  if (seconds < 3600) return `${Math.round(seconds / 60)} min`;
  if (seconds < 86400) return `${(seconds / 3600).toFixed(1)} h`;
  return `${(seconds / 86400).toFixed(1)} d`;
}

/** @param {number} n */
export const count = (n) => n.toLocaleString("en");

/**
 * @param {string} href
 * @param {string} text
 */
export function link(href, text) {
  const a = document.createElement("a");
  a.href = href;
  a.textContent = text;
  return a;
}

/** @param {(Node | string)[]} cells */
export function row(cells) {
  const tr = document.createElement("tr");
  for (const cell of cells) {
    const td = document.createElement("td");
    td.append(cell);
    tr.append(td);
  }
  return tr;
}

/**
 * A progress bar with its words, for a list's row.
 * @param {number} done
 * @param {number} total
 * @param {string} label what it counts
 */
export function bar(done, total, label) {
  const meter = document.createElement("progress");
  meter.max = Math.max(total, 1);
  meter.value = done;
  meter.setAttribute("aria-label", label);
  return meter;
}
