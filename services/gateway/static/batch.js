// One batch: polls GET /v1/batches/{id} (a page of its items) until it is done; its items link
// to their jobs, and its results download as CSV or JSON (through fetch: the API wants the key).

import { getBlobUrl, getJson, withLogin } from "/admin/static/api.js";
import { el, fillRows, showError, statusBadge, time } from "/admin/static/format.js";

const POLL_MS = 2000;
const PAGE_SIZE = 50;
const batchId = decodeURIComponent(location.pathname.split("/").pop());
const path = `/v1/batches/${encodeURIComponent(batchId)}`;
let start = 0;
let timer = null;

function definitions(target, entries) {
  target.replaceChildren(...entries.flatMap(([name, value]) => [
    el("dt", {}, name), el("dd", { "data-name": name }, String(value))]));
}

function itemRow(item, index) {
  const job = item.job_id
    ? el("a", { href: `/admin/jobs/${encodeURIComponent(item.job_id)}`, class: "mono" }, item.job_id) : "–";
  return el("tr", { "data-sku": item.sku },
    el("td", { class: "num" }, String(start + index + 1)),
    el("td", {}, item.sku),
    el("td", {}, job),
    el("td", { class: "status-cell" }, item.status ? statusBadge(item.status) : statusBadge("rejected")),
    el("td", { class: "problem" }, item.error ?? ""));
}

function render(batch) {
  document.getElementById("batch-id").textContent = batch.id;
  document.getElementById("batch-progress").value = batch.progress;
  document.getElementById("batch-percent").textContent = `${Math.round(batch.progress * 100)} %`
    + (batch.done ? " · done" : "");
  definitions(document.getElementById("facts"), [
    ["tenant", batch.tenant], ["items", batch.count], ["created", time(batch.created_at)],
    ["completed", time(batch.completed_at)], ["webhook", batch.webhook ? batch.webhook.state : "none"]]);
  definitions(document.getElementById("counts"), Object.entries(batch.counts));
  fillRows(document.querySelector("#items tbody"), batch.items.map(itemRow), "No items");
  document.getElementById("older").disabled = !batch.next_cursor;
  document.getElementById("newer").disabled = start === 0;
  document.getElementById("updated").textContent = `updated ${new Date().toLocaleTimeString()}`;
}

async function refresh() {
  clearTimeout(timer);
  let done = false;
  try {
    const batch = await getJson(`${path}?cursor=${start}&limit=${PAGE_SIZE}`);
    render(batch);
    done = batch.done;
    showError(null);
  } catch (error) {
    showError(error);
  }
  if (!done) timer = setTimeout(refresh, POLL_MS);
}

async function download(format) {
  try {
    const link = el("a", { href: await getBlobUrl(`${path}/results?format=${format}`),
      download: `batch-${batchId}.${format}` });
    document.body.append(link);
    link.click();
    link.remove();
  } catch (error) {
    showError(error);
  }
}

withLogin(() => {
  document.getElementById("older").addEventListener("click", () => {
    start += PAGE_SIZE;
    refresh();
  });
  document.getElementById("newer").addEventListener("click", () => {
    start = Math.max(0, start - PAGE_SIZE);
    refresh();
  });
  document.getElementById("export-csv").addEventListener("click", () => download("csv"));
  document.getElementById("export-json").addEventListener("click", () => download("json"));
  refresh();
});
