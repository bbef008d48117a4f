"""Every problem ``type`` the API answers and every job ``error.code`` a job can end with, each
with what it means and what to do; ``GET /problems`` shows them (the OpenAPI document links
there). ``tests/services/gateway/test_problem_types.py`` keeps the lists complete."""

from html import escape

from fastapi import APIRouter
from fastapi.responses import HTMLResponse

from services.gateway.problems import TYPE_PREFIX

# code -> (HTTP statuses, meaning and remedy)
PROBLEMS: dict[str, tuple[str, str]] = {
    "bad-request": ("400", "The HTTP request itself could not be parsed (a malformed request line or header)."),
    "unauthenticated": ("401", "No API key was sent: send `Authorization: Bearer <key>`."),
    "invalid-api-key": ("401", "The key is unknown or revoked."),
    "forbidden": ("403", "The key may not do this (another tenant's data, or an admin view)."),
    "job-not-found": ("404", "No job with this id is visible to your key (or it expired)."),
    "batch-not-found": ("404", "No batch with this id is visible to your key (or it expired)."),
    "artifact-not-found": ("404", "The job has no artifact of that name (yet, or any more)."),
    "docs-asset-not-found": ("404", "A script of /docs or /redoc is not installed (`npm ci`)."),
    "viewer-not-installed": ("404", "The dashboard's 3D viewer is not installed (`npm ci`)."),
    "job-finished": ("409", "The job has already succeeded or failed: there is nothing to cancel."),
    "job-running": ("409", "A running job cannot be deleted: cancel it, then delete it once it stopped."),
    "job-not-retryable": ("409", "Only failed or canceled jobs that were not deleted can be retried."),
    "no-webhook-event": ("409", "The job has no webhook URL or has not ended: there is no event to send."),
    "idempotency-key-in-flight": ("409", "A request with this Idempotency-Key is still being processed: retry later."),
    "body-too-large": ("413", "The request body is over GD_MAX_BODY_BYTES."),
    "too-many-pixels": ("413", "The photo has more pixels than GD_MAX_PIXELS."),
    "unsupported-image-format": ("415", "The photo is not JPEG, PNG or WebP by its content."),
    "range-not-satisfiable": ("416", "The Range starts past the artifact's end (its size is in Content-Range)."),
    "validation-error": ("422", "A field is missing or invalid; `errors` lists each one."),
    "empty-image": ("422", "The photo is empty (0 bytes)."),
    "unreadable-image": ("422", "The photo's header cannot be read."),
    "truncated-image": ("422", "The photo's data is truncated or corrupt."),
    "image-too-small": ("422", "A side of the photo is under GD_MIN_SIDE pixels."),
    "invalid-cursor": ("422", "The cursor is not one this API returned."),
    "idempotency-key-reused": ("422", "This Idempotency-Key was used with a different request: use a new key."),
    "webhook-url-not-allowed": ("422", "The webhook URL is not public https (or points into a private network)."),
    "image-url-not-allowed": ("422", "The photo's URL is not public https (or points into a private network)."),
    "back-image-url-not-allowed": ("422", "The back photo's URL is not public https (or into a private network)."),
    "rate-limited": ("429", "Over your submissions per window: wait Retry-After seconds (RateLimit headers)."),
    "too-many-queued-jobs": ("429", "Too many of your jobs are waiting: retry once some have run."),
    "not-ready": ("503", "The gateway cannot reach its store or queue: retry later."),
    "queue-unavailable": ("503", "The job queue is unavailable: nothing was accepted; retry later."),
    "storage-unavailable": ("503", "The artifact storage is unavailable: nothing was accepted; retry later."),
    "retry-unavailable": ("503", "The retry could not be queued: retry later."),
}
# error.code of a failed job -> meaning and remedy
JOB_ERRORS: dict[str, str] = {
    "no-garment": "No top or bottom was found in the photo.",
    "unsupported-garment": "The photo shows a garment we do not digitize (a dress, a skirt, a coat...).",
    "digitize-failed": "The garment was found but could not be digitized (too few usable landmarks...).",
    "unreadable-image": "The worker could not decode the photo.",
    "unsupported-image-format": "The photo fetched from image_url is not JPEG, PNG or WebP.",
    "image-unreachable": "image_url could not be fetched (no answer, not 200, a redirect, too slow).",
    "image-too-large": "image_url answered more bytes than the upload limit.",
    "model-missing": "The worker has no landmark network: an operator must install one.",
    "timeout": "The job ran past the task's time limit.",
    "worker-lost": "The worker running the job died, and the job had no attempt left.",
    "queue-unavailable": "The job was recorded but never reached the queue (the gateway answered 503).",
    "internal-error": "An unexpected error stopped the job; the operator's logs have it.",
}
router = APIRouter(include_in_schema=False)


@router.get("/problems")
def problems_page() -> HTMLResponse:
    rows = "".join(
        f'<tr id="{code}"><td><code>{TYPE_PREFIX}{code}</code></td><td>{status}</td><td>{escape(text)}</td></tr>'
        for code, (status, text) in PROBLEMS.items()
    )
    errors = "".join(
        f'<tr id="job-{code}"><td><code>{code}</code></td><td>{escape(text)}</td></tr>'
        for code, text in JOB_ERRORS.items()
    )
    return HTMLResponse(
        "<!doctype html><html lang=en><meta charset=utf-8><title>Problem types · Garment digitizer</title>"
        "<h1>Problem types</h1><p>Every error answer is an RFC 9457 <code>application/problem+json</code> "
        "document whose <code>type</code> is one of these.</p>"
        f"<table><tr><th>type</th><th>status</th><th>meaning</th></tr>{rows}</table>"
        "<h2>Job errors</h2><p>A failed job's <code>error.code</code>.</p>"
        f"<table><tr><th>code</th><th>meaning</th></tr>{errors}</table></html>"
    )
