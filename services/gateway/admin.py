"""The admin dashboard (``GET /admin``) and its JSON API (``/v1/admin``).

The pages are static files: plain HTML, CSS and ES modules in ``static/``, plus
``@google/model-viewer`` from ``node_modules`` (``npm ci``). They hold no data and need no
key; their scripts ask for the admin key once per browser tab (kept in ``sessionStorage``)
and send it as a bearer header to ``/v1/jobs``, ``/v1/batches`` and ``/v1/admin/overview``.
"""

from pathlib import Path

from fastapi import APIRouter, Depends, FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

from api_schemas.admin import AdminOverview, QueueDepth
from api_schemas.jobs import Problem
from services.gateway.deps import BrokerDep, JobStoreDep, WorkersDep, require_admin
from services.gateway.metrics import queue_depths
from services.gateway.problems import ProblemError
from services.settings import ROOT

STATIC = Path(__file__).with_name("static")
MODEL_VIEWER = ROOT / "node_modules" / "@google" / "model-viewer" / "dist" / "model-viewer.min.js"
# The pages load only their own scripts; artifacts are shown from blob: URLs made by fetch.
# model-viewer compiles its mesh decoder (WebAssembly) and styles its shadow DOM inline.
PAGE_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'; "
    "style-src 'self' 'unsafe-inline'; img-src 'self' blob: data:; "
    "connect-src 'self' blob: data:; worker-src 'self' blob:; object-src 'none'; "
    "base-uri 'none'; form-action 'self'; frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-cache",
}


api = APIRouter(prefix="/v1/admin", tags=["admin"], dependencies=[Depends(require_admin)])
pages = APIRouter(prefix="/admin", include_in_schema=False)


@api.get(
    "/overview",
    response_model=AdminOverview,
    operation_id="adminOverview",
    summary="Queue depths, live workers and job counts",
    responses={code: {"model": Problem} for code in (401, 403)},
)
def overview(jobs: JobStoreDep, workers: WorkersDep, broker: BrokerDep) -> AdminOverview:
    """What the dashboard shows above the job table. Workers are those whose heartbeat is
    recent; admin keys only."""
    waiting, unacked = queue_depths(broker)
    return AdminOverview(
        jobs=jobs.count_by_status(),
        queues=QueueDepth(waiting=waiting, unacked=unacked),
        workers=workers.alive(),
        heartbeat_ttl_s=workers.ttl_s,
    )


@pages.get("")
def jobs_page() -> FileResponse:
    return FileResponse(STATIC / "jobs.html", headers=PAGE_HEADERS)


@pages.get("/jobs/{job_id}")
def job_page() -> FileResponse:
    """One page for every id: its script reads the id from the path and asks the API."""
    return FileResponse(STATIC / "job.html", headers=PAGE_HEADERS)


@pages.get("/batches/{batch_id}")
def batch_page() -> FileResponse:
    return FileResponse(STATIC / "batch.html", headers=PAGE_HEADERS)


@pages.get("/vendor/model-viewer.min.js")
def model_viewer() -> FileResponse:
    if not MODEL_VIEWER.is_file():
        raise ProblemError(404, "viewer-not-installed", "@google/model-viewer is not installed; run `npm ci`")
    return FileResponse(MODEL_VIEWER, media_type="text/javascript", headers={"Cache-Control": "public, max-age=86400"})


def install(app: FastAPI) -> None:
    """Serve the dashboard and its API from ``app``."""
    app.include_router(api)
    app.include_router(pages)
    app.mount("/admin/static", StaticFiles(directory=STATIC), name="admin-static")
