"""The FastAPI application. Serve it with::

uvicorn --factory services.gateway.app:create_app --host 127.0.0.1 --port 8000
"""

from typing import Any

import redis
from fastapi import FastAPI

from services.gateway import (
    admin,
    batches,
    docs,
    health,
    hooks,
    jobs,
    metrics,
    problem_types,
    problems,
    webhook_docs,
)
from services.gateway.apikeys import KeyRegistry
from services.gateway.queue import JobQueue
from services.gateway.requests import RequestIdMiddleware
from services.gateway.uploads import BodyLimitMiddleware
from services.logs import configure_logging
from services.settings import Settings, get_settings
from services.store.artifact_store import artifact_store
from services.store.batches import BatchStore
from services.store.connection import redis_client
from services.store.idempotency import IdempotencyStore
from services.store.jobs import JobStore
from services.store.limits import TenantLimits
from services.store.metrics import MetricsStore
from services.store.workers import WorkerRegistry
from services.webhooks.addresses import parse_networks
from services.webhooks.delivery import Webhooks

DESCRIPTION = """Turns catalog photos of tops and bottoms (T-shirts, long sleeves, tank tops,
trousers, shorts) into UV atlases and GLB garments.

Submit a photo with `POST /v1/jobs` (or a catalog with `POST /v1/batches`), poll
`GET /v1/jobs/{id}` (or receive the webhook), then download the artifacts. Every error is an
RFC 9457 `application/problem+json` document; every answer carries `X-Request-Id` (yours, when
you send one), which the gateway's log records name.
"""


class Gateway(FastAPI):
    """The FastAPI app whose OpenAPI document answers every error as a problem."""

    def openapi(self) -> dict[str, Any]:
        if self.openapi_schema is None:
            self.openapi_schema = problems.document(super().openapi())
        return self.openapi_schema


def create_app(settings: Settings | None = None) -> FastAPI:
    """The gateway with its stores, queue and routes; ``services.gateway.deps`` reads the
    stores and the queue from ``app.state``."""
    settings = settings or get_settings()
    if settings.metrics_token is None and settings.environment not in ("development", "test"):
        raise ValueError(f"set GD_METRICS_TOKEN: GET /metrics needs a bearer token in {settings.environment}")
    configure_logging(settings, "gateway")
    app = Gateway(
        title="Garment digitizer",
        version="1.0.0",
        description=DESCRIPTION,
        docs_url=None,  # services.gateway.docs serves both with local assets
        redoc_url=None,
        openapi_tags=[
            {"name": "jobs", "description": "Digitization jobs and their artifacts."},
            {"name": "batches", "description": "Catalog batches: one job per SKU, photos by URL."},
            {"name": "webhooks", "description": "Your webhook signing secret, its rotation, test events."},
            {"name": "admin", "description": "The dashboard's view of the deployment (admin keys)."},
            {"name": "health", "description": "Probes for orchestrators."},
        ],
    )
    client = redis_client(settings)
    app.state.settings = settings
    app.state.redis = client
    app.state.jobs = JobStore(client, settings.key_prefix, settings.job_retention_s)
    app.state.idempotency = IdempotencyStore(client, settings.key_prefix, settings.idempotency_ttl_s)
    app.state.limits = TenantLimits(
        client,
        app.state.jobs,
        settings.key_prefix,
        settings.rate_limit_jobs,
        settings.rate_limit_window_s,
        settings.max_queued_jobs,
    )
    app.state.keys = KeyRegistry(client, settings)
    app.state.artifacts = artifact_store(settings)
    app.state.metrics = MetricsStore(client, settings.key_prefix)
    app.state.workers = WorkerRegistry(client, settings.key_prefix)
    # The queues live on the broker, which may be another Redis than the job store.
    app.state.broker_redis = (
        client
        if settings.broker == settings.redis_url
        else redis.Redis.from_url(settings.broker, socket_timeout=5, socket_connect_timeout=5)
    )
    app.state.queue = JobQueue(settings)
    app.state.webhooks = Webhooks(settings, client, app.state.jobs)
    app.state.batches = BatchStore(client, app.state.jobs, settings.key_prefix, settings.job_retention_s)
    app.state.webhook_networks = parse_networks(settings.webhook_allow_networks)
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    app.add_middleware(RequestIdMiddleware)  # added last: the outermost
    problems.install(app)
    app.include_router(jobs.router)
    app.include_router(hooks.router)
    app.include_router(batches.router)
    app.include_router(health.router)
    app.include_router(metrics.router)
    app.include_router(docs.router)
    app.include_router(problem_types.router)
    webhook_docs.install(app)
    admin.install(app)
    return app
