"""The FastAPI application. Serve it with::

    uvicorn --factory services.gateway.app:create_app --host 127.0.0.1 --port 8000
"""

from fastapi import FastAPI

from services.gateway import health, jobs, problems
from services.gateway.apikeys import KeyRegistry
from services.gateway.queue import JobQueue
from services.gateway.uploads import BodyLimitMiddleware
from services.settings import Settings, get_settings
from services.store.artifacts import LocalArtifactStore
from services.store.connection import redis_client
from services.store.idempotency import IdempotencyStore
from services.store.jobs import JobStore
from services.webhooks.addresses import parse_networks

DESCRIPTION = """Turns catalog photos of T-shirts and trousers into UV atlases and GLB garments.

Submit a photo with `POST /v1/jobs`, poll `GET /v1/jobs/{id}` (or receive the webhook), then
download the artifacts. Every error is an RFC 9457 `application/problem+json` document.
"""


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()
    app = FastAPI(title="Garment digitizer", version="1.0.0", description=DESCRIPTION,
                  openapi_tags=[{"name": "jobs", "description": "Digitization jobs and their artifacts."},
                                {"name": "health", "description": "Probes for orchestrators."}])
    client = redis_client(settings)
    app.state.settings = settings
    app.state.redis = client
    app.state.jobs = JobStore(client, settings.key_prefix, settings.job_retention_s)
    app.state.idempotency = IdempotencyStore(client, settings.key_prefix, settings.idempotency_ttl_s)
    app.state.keys = KeyRegistry(client, settings)
    app.state.artifacts = LocalArtifactStore(settings.storage_dir)
    app.state.queue = JobQueue(settings)
    app.state.webhook_networks = parse_networks(settings.webhook_allow_networks)
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    problems.install(app)
    app.include_router(jobs.router)
    app.include_router(health.router)

    def openapi() -> dict:
        if app.openapi_schema is None:
            FastAPI.openapi(app)
            problems.document(app.openapi_schema)
        return app.openapi_schema

    app.openapi = openapi
    return app
