// One job: polls GET /v1/jobs/{id} until the job ends; shows its images, 3D models (with
// @google/model-viewer), timings, quality figures, error and webhook deliveries.

import { getBlobUrl, getJson, postJson, withLogin } from "/admin/static/api.js";
import { duration, el, fillRows, jobDuration, number, showError, statusBadge, time } from "/admin/static/format.js";

const POLL_MS = 2000;
const TERMINAL = new Set(["succeeded", "failed", "canceled"]);
// Shown when present, in this order: the photo, what the network saw, what was made of it.
const TYPE_NAMES = { tshirt: "T-shirt", long_sleeve: "Long sleeve", tank_top: "Tank top", trousers: "Trousers",
  shorts: "Shorts" };
const typeName = (type) => TYPE_NAMES[type] ?? type;
// Every garment type's artifacts, in the order of the types.
const IMAGES = [["input_image", "Photo"], ["input_back_image", "Back photo"],
  ["overlay.png", "Landmarks and segmentation"],
  ...Object.keys(TYPE_NAMES).flatMap((type) => [[`${type}_atlas.png`, `${typeName(type)} atlas`],
    [`${type}_atlas_raw.png`, `${typeName(type)} atlas before inpainting`]])];
const MODELS = [...Object.keys(TYPE_NAMES).map((type) => [`${type}_garment.glb`, typeName(type)]),
  ["outfit.glb", "Outfit on the avatar"]];
// What each quality figure says, and where it turns doubtful and bad (docs/service.md). Figures
// without bounds are shown without a verdict.
const QUALITY = {
  texture_seen: ["share of the atlas seen in the photo", { good: 0.35, doubtful: 0.2 }],
  texture_seen_back: ["share seen in the back photo (0 without one)", null],
  texture_copied: ["share filled from the front (the back's strategy)", null],
  texture_inpainted: ["share invented by the hole fill", { good: 0.15, doubtful: 0.3, lower: true }],
  landmark_confidence_mean: ["mean confidence of the landmarks", { good: 0.5, doubtful: 0.3 }],
  landmark_confidence_min: ["least sure landmark", { good: 0.3, doubtful: 0.15 }],
  landmarks_visible: ["landmarks on the garment itself (not hidden)", { good: 4, doubtful: 2 }],
};
const jobId = decodeURIComponent(location.pathname.split("/").pop());
const blobs = new Map(); // artifact name -> Promise of a blob: URL, each fetched once
let viewerStarted = false;
let timer = null; // the next poll

function artifactUrl(name) {
  if (!blobs.has(name)) blobs.set(name, getBlobUrl(`/v1/jobs/${encodeURIComponent(jobId)}/artifacts/${name}`));
  return blobs.get(name);
}

// "Long sleeve (top, network 0.97)": each digitized type, its category, how its type was chosen
// and the network's confidence in it.
function detected(result) {
  if (!result) return null;
  return result.garments.map((type) => {
    const info = result.types?.[type];
    if (!info) return typeName(type);
    const sure = typeof info.confidence === "number" ? ` ${info.confidence.toFixed(2)}` : "";
    return `${typeName(type)} (${info.category}, ${info.type_source}${sure})`;
  }).join(", ");
}

function renderHeader(job) {
  document.title = `${job.id} · Garment digitizer`;
  document.getElementById("job-id").textContent = job.id;
  document.getElementById("job-status").replaceChildren(statusBadge(job.status));
  document.getElementById("app").dataset.status = job.status;
  const progress = document.getElementById("job-progress");
  progress.hidden = job.status !== "running";
  progress.querySelector("progress").value = job.progress;
  document.getElementById("job-stage").textContent = job.stage ?? "";
  document.getElementById("job-error").hidden = !job.error;
  document.getElementById("error-code").textContent = job.error?.code ?? "";
  document.getElementById("error-detail").textContent = job.error?.detail ?? "";
  const facts = [["Tenant", job.tenant], ["Garment", job.garment], ["Detected", detected(job.result)],
    ["Warnings", job.result?.warnings?.length ? job.result.warnings.join("; ") : null],
    ["Attempts", job.attempts], ["Created", time(job.created_at)], ["Started", time(job.started_at)],
    ["Finished", time(job.finished_at)], ["Duration", duration(jobDuration(job))],
    ["Cancel requested", job.cancel_requested ? "yes" : null], ["Retry of", job.retry_of],
    ["Batch", job.batch_id], ["Webhook URL", job.webhook_url],
    ["Metadata", Object.keys(job.metadata).length ? JSON.stringify(job.metadata) : null]];
  document.getElementById("facts").replaceChildren(...facts.filter(([, value]) => value !== null && value !== undefined)
    .flatMap(([name, value]) => [el("dt", {}, name), el("dd", {}, String(value))]));
}

function renderResult(job) {
  const timings = Object.entries(job.result?.timings_ms ?? {});
  fillRows(document.getElementById("timings"),
    timings.map(([stage, ms]) => el("tr", {}, el("td", {}, stage), el("td", { class: "num" }, duration(ms)))),
    "none yet");
  const quality = Object.entries(job.result?.quality ?? {}).flatMap(([garment, figures]) =>
    Object.entries(figures).map(([name, value]) => {
      const [meaning, bounds] = QUALITY[name] ?? ["", null];
      const verdict = bounds && typeof value === "number" ? judge(value, bounds) : null;
      return el("tr", { "data-figure": name, "data-verdict": verdict },
        el("td", {}, garment), el("td", {}, name),
        el("td", { class: `num${verdict ? ` verdict-${verdict}` : ""}`, title: verdict }, number(value)),
        el("td", { class: "muted" }, meaning));
    }));
  fillRows(document.getElementById("quality"), quality, "none yet");
}

function judge(value, { good, doubtful, lower = false }) {
  const better = (a, b) => (lower ? a <= b : a >= b);
  return better(value, good) ? "good" : better(value, doubtful) ? "doubtful" : "bad";
}

async function act(button, path, done) {
  const message = document.getElementById("action-message");
  button.disabled = true;
  try {
    done(await postJson(path));
  } catch (error) {
    message.textContent = `${button.textContent}: ${error.message}`;
  } finally {
    button.disabled = false;
  }
}

function renderActions(job) {
  const ended = TERMINAL.has(job.status);
  document.getElementById("cancel").hidden = ended || job.cancel_requested;
  document.getElementById("retry").hidden = !["failed", "canceled"].includes(job.status) || Boolean(job.deleted_at);
  document.getElementById("redeliver").hidden = !ended || !job.webhook_url;
}

function wireActions() {
  const path = `/v1/jobs/${encodeURIComponent(jobId)}`;
  const message = document.getElementById("action-message");
  const cancel = document.getElementById("cancel");
  cancel.addEventListener("click", () => act(cancel, `${path}/cancel`, (job) => {
    message.textContent = job.status === "canceled" ? "Canceled." : "It stops at its next stage.";
    poll();
  }));
  const retry = document.getElementById("retry");
  retry.addEventListener("click", () => act(retry, `${path}/retry`, (job) => {
    location.assign(`/admin/jobs/${encodeURIComponent(job.id)}`);
  }));
  const redeliver = document.getElementById("redeliver");
  redeliver.addEventListener("click", () => act(redeliver, `${path}/webhook/redeliver`, () => {
    message.textContent = "The event is on its way again.";
    poll();
  }));
}

function renderWebhook(job) {
  const webhook = job.webhook;
  document.getElementById("webhook-summary").textContent = !job.webhook_url ? "The job has no webhook URL."
    : !webhook ? "Sent when the job ends."
    : `${webhook.event}: ${webhook.state}` + (webhook.next_attempt_at && webhook.state === "pending"
      ? `, next attempt ${time(webhook.next_attempt_at)}` : "");
  const rows = (webhook?.attempts ?? []).map((attempt, i) => el("tr", { "data-attempt": i + 1 },
    el("td", { class: "num" }, String(i + 1)), el("td", {}, time(attempt.at)),
    el("td", { class: "num" }, attempt.status_code === null ? "–" : String(attempt.status_code)),
    el("td", { class: "problem" }, attempt.error ?? ""), el("td", { class: "num" }, duration(attempt.duration_ms))));
  fillRows(document.getElementById("webhook"), rows, "no attempt yet");
}

function renderArtifacts(job) {
  const items = job.artifacts.map((artifact) => {
    const link = el("a", { href: "#", "data-artifact": artifact.name }, artifact.name);
    link.addEventListener("click", async (event) => {
      event.preventDefault();
      const download = el("a", { href: await artifactUrl(artifact.name), download: artifact.name });
      download.click();
    });
    return el("li", {}, link, el("span", { class: "muted" }, ` ${artifact.content_type}, ${number(artifact.size)} bytes`));
  });
  document.getElementById("artifacts").replaceChildren(...items);
}

async function renderImages(job) {
  const names = new Set(job.artifacts.map((artifact) => artifact.name));
  const gallery = document.getElementById("images");
  for (const [name, caption] of IMAGES) {
    if (!names.has(name) || gallery.querySelector(`[data-artifact="${name}"]`)) continue;
    const image = el("img", { alt: caption, "data-artifact": name });
    gallery.append(el("figure", {}, image, el("figcaption", {}, caption)));
    image.src = await artifactUrl(name);
  }
}

async function showModel(name) {
  const viewer = document.getElementById("viewer");
  const message = document.getElementById("viewer-message");
  for (const button of document.querySelectorAll("#models button")) button.ariaPressed = button.value === name;
  viewer.dataset.loaded = "";
  message.textContent = `Loading ${name}…`;
  viewer.src = await artifactUrl(name);
  viewer.dataset.model = name;
}

async function renderModels(job) {
  const card = document.getElementById("viewer-card");
  const names = new Set(job.artifacts.map((artifact) => artifact.name));
  const models = MODELS.filter(([name]) => names.has(name));
  if (!models.length || viewerStarted) return;
  viewerStarted = true;
  await import("/admin/vendor/model-viewer.min.js");
  const viewer = document.getElementById("viewer");
  const message = document.getElementById("viewer-message");
  viewer.addEventListener("load", () => {
    viewer.dataset.loaded = viewer.dataset.model;
    message.textContent = `${viewer.dataset.model}: drag to turn, scroll to zoom.`;
  });
  viewer.addEventListener("error", (event) => {
    message.textContent = `The model could not be shown (${event.detail?.type ?? "error"}).`;
  });
  document.getElementById("models").replaceChildren(...models.map(([name, label]) => {
    const button = el("button", { type: "button", value: name }, label);
    button.addEventListener("click", () => showModel(name));
    return button;
  }));
  card.hidden = false;
  await showModel(models[0][0]);
}

async function poll() {
  clearTimeout(timer);
  let job;
  try {
    job = await getJson(`/v1/jobs/${encodeURIComponent(jobId)}`);
    showError(null);
  } catch (error) {
    if (error.status === 404) {
      document.getElementById("job-id").textContent = jobId;
      document.getElementById("job-status").textContent = "not found";
      return;
    }
    showError(error);
    timer = setTimeout(poll, POLL_MS);
    return;
  }
  renderHeader(job);
  renderActions(job);
  renderResult(job);
  renderWebhook(job);
  renderArtifacts(job);
  // A webhook is delivered after its job ends: poll while it is pending.
  const webhookPending = job.webhook ? job.webhook.state === "pending" : Boolean(job.webhook_url);
  if (!TERMINAL.has(job.status) || webhookPending) {
    timer = setTimeout(poll, POLL_MS);
  }
  try {
    await Promise.all([renderImages(job), renderModels(job)]);
  } catch (error) {
    showError(error);
  }
}

withLogin(() => {
  wireActions();
  poll();
});
