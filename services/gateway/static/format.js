// Small DOM and formatting helpers shared by the dashboard pages. Text always goes in
// through textContent: job fields (metadata, errors, tenants) are never parsed as HTML.

/** An element with attributes and children (strings become text nodes). */
export function el(tag, attributes = {}, ...children) {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(attributes)) {
    if (value !== null && value !== undefined && value !== false) node.setAttribute(name, value === true ? "" : value);
  }
  node.append(...children.filter((child) => child !== null && child !== undefined));
  return node;
}

export function statusBadge(status) {
  return el("span", { class: `status status-${status}` }, status);
}

export function time(iso) {
  return iso ? new Date(iso).toLocaleString(undefined, { dateStyle: "short", timeStyle: "medium" }) : "–";
}

/** Milliseconds as "850 ms", "12.3 s" or "4 min 05 s". */
export function duration(ms) {
  if (ms === null || ms === undefined || Number.isNaN(ms)) return "–";
  if (ms < 1000) return `${Math.round(ms)} ms`;
  if (ms < 60000) return `${(ms / 1000).toFixed(1)} s`;
  const seconds = Math.round(ms / 1000);
  return `${Math.floor(seconds / 60)} min ${String(seconds % 60).padStart(2, "0")} s`;
}

/** How long a job has run (until now while it runs). */
export function jobDuration(job) {
  if (!job.started_at) return null;
  const end = job.finished_at ? new Date(job.finished_at) : new Date();
  return end - new Date(job.started_at);
}

export function number(value) {
  return typeof value === "number" ? value.toLocaleString(undefined, { maximumFractionDigits: 4 }) : String(value);
}

/** Replace the rows of `tbody`; `empty` is shown in one cell when there are none. */
export function fillRows(tbody, rows, empty) {
  const columns = tbody.closest("table").querySelectorAll("thead th").length;
  tbody.replaceChildren(...(rows.length ? rows : [el("tr", {}, el("td", { colspan: columns, class: "empty" }, empty))]));
}

export function showError(error) {
  const banner = document.getElementById("error");
  banner.hidden = !error;
  banner.textContent = !error ? "" : error.status ? `The gateway answered ${error.status}: ${error.message}`
    : `Could not reach the gateway: ${error.message}`;
}
