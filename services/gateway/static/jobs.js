// The job table: polls GET /v1/jobs (filters, cursor pages), GET /v1/admin/overview and the
// latest batches (GET /v1/batches, counts only).

import { getJson, withLogin } from "/admin/static/api.js";
import { duration, el, fillRows, jobDuration, showError, statusBadge, time } from "/admin/static/format.js";

const POLL_MS = 2000;
const PAGE_SIZE = 25;
const BATCHES_SHOWN = 10;
const cursors = []; // the cursor of each page before the current one
let cursor = null;
let nextCursor = null;
let timer = null;

function query() {
  const params = new URLSearchParams({ limit: PAGE_SIZE });
  const form = document.getElementById("filters").elements;
  for (const name of ["status", "garment", "tenant"]) {
    const value = form[name].value.trim();
    if (value) params.set(name, value);
  }
  const search = form.search.value.trim();
  if (search) params.set("meta", search.includes(":") ? search : `sku:${search}`);
  for (const name of ["created_after", "created_before"]) {
    if (form[name].value) params.set(name, new Date(form[name].value).toISOString());
  }
  if (cursor) params.set("cursor", cursor);
  return params;
}

function jobRow(job) {
  const stage = job.status === "running"
    ? el("span", {}, `${job.stage ?? ""} `, el("progress", { max: 1, value: job.progress }))
    : "";
  return el("tr", { "data-job-id": job.id, "data-status": job.status },
    el("td", { class: "mono" }, el("a", { href: `/admin/jobs/${encodeURIComponent(job.id)}` }, job.id)),
    el("td", {}, job.tenant),
    el("td", { class: "status-cell" }, statusBadge(job.status)),
    el("td", {}, job.garment),
    el("td", {}, stage),
    el("td", { class: "num" }, String(job.attempts)),
    el("td", {}, time(job.created_at)),
    el("td", { class: "num" }, duration(jobDuration(job))),
    el("td", { class: "problem" }, job.error ? job.error.code : ""));
}

function counts(batch) {
  return Object.entries(batch.counts).map(([status, n]) => `${status} ${n}`).join(", ");
}

function batchRow(batch) {
  return el("tr", { "data-batch-id": batch.id, "data-done": batch.done ? "true" : "false" },
    el("td", { class: "mono" }, el("a", { href: `/admin/batches/${encodeURIComponent(batch.id)}` }, batch.id)),
    el("td", {}, batch.tenant),
    el("td", {}, time(batch.created_at)),
    el("td", { class: "num" }, String(batch.count)),
    el("td", {}, el("progress", { max: 1, value: batch.progress }), ` ${Math.round(batch.progress * 100)} %`),
    el("td", {}, counts(batch)),
    el("td", {}, time(batch.completed_at)));
}

function workerRow(worker) {
  const running = worker.active.map((task) => task.job_id
    ? el("a", { href: `/admin/jobs/${encodeURIComponent(task.job_id)}`, class: "mono" }, task.job_id)
    : task.task);
  return el("tr", { "data-worker": worker.name },
    el("td", { class: "mono" }, worker.name),
    el("td", {}, worker.queues.join(", ")),
    el("td", { class: "num" }, String(worker.concurrency)),
    el("td", {}, ...(running.length ? running : ["idle"])),
    el("td", {}, time(worker.seen_at)));
}

function definitions(target, entries) {
  target.replaceChildren(...entries.flatMap(([name, value]) => [
    el("dt", {}, name), el("dd", { "data-name": name }, String(value))]));
}

function renderOverview(overview) {
  definitions(document.getElementById("queues"), [
    ...Object.entries(overview.queues.waiting).map(([queue, n]) => [`${queue} waiting`, n]),
    ["running (unacked)", overview.queues.unacked]]);
  definitions(document.getElementById("counts"), Object.entries(overview.jobs));
  fillRows(document.getElementById("workers"), overview.workers.map(workerRow),
    `No worker heartbeat in the last ${overview.heartbeat_ttl_s} s`);
}

async function refresh() {
  clearTimeout(timer);
  try {
    const [page, overview, batches] = await Promise.all([
      getJson(`/v1/jobs?${query()}`),
      getJson("/v1/admin/overview"),
      getJson(`/v1/batches?limit=${BATCHES_SHOWN}&items=0`),
    ]);
    fillRows(document.querySelector("#jobs tbody"), page.items.map(jobRow), "No jobs match");
    fillRows(document.querySelector("#batches tbody"), batches.items.map(batchRow), "No batches yet");
    renderOverview(overview);
    nextCursor = page.next_cursor;
    document.getElementById("older").disabled = !nextCursor;
    document.getElementById("newer").disabled = cursors.length === 0;
    document.getElementById("updated").textContent = `updated ${new Date().toLocaleTimeString()}`;
    showError(null);
  } catch (error) {
    showError(error);
  }
  timer = setTimeout(refresh, POLL_MS);
}

function firstPage() {
  cursors.length = 0;
  cursor = null;
  refresh();
}

withLogin(() => {
  const filters = document.getElementById("filters");
  filters.addEventListener("change", firstPage);
  filters.addEventListener("reset", () => setTimeout(firstPage));
  filters.addEventListener("submit", (event) => {
    event.preventDefault();
    firstPage();
  });
  document.getElementById("older").addEventListener("click", () => {
    cursors.push(cursor);
    cursor = nextCursor;
    refresh();
  });
  document.getElementById("newer").addEventListener("click", () => {
    cursor = cursors.pop() ?? null;
    refresh();
  });
  refresh();
});
