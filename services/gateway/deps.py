"""The gateway's dependencies, typed: what ``create_app`` put on ``app.state``, and the
principal of the request's API key.

Each is an ``Annotated`` type to declare as an endpoint's parameter (``jobs: JobStoreDep``).
The getters are async so that FastAPI calls them on the event loop: a sync one would cost
each request a trip to the thread pool.
"""

from typing import Annotated

import redis
from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.concurrency import run_in_threadpool

from services.gateway.apikeys import KeyRegistry, Principal
from services.gateway.problems import ProblemError
from services.gateway.queue import JobQueue
from services.settings import Settings
from services.store.artifacts import ArtifactStore
from services.store.batches import BatchStore
from services.store.idempotency import IdempotencyStore
from services.store.jobs import JobStore
from services.store.limits import TenantLimits
from services.store.metrics import MetricsStore
from services.store.workers import WorkerRegistry
from services.webhooks.addresses import Network
from services.webhooks.delivery import Webhooks


async def get_app_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_redis(request: Request) -> redis.Redis:
    """The job store's client."""
    return request.app.state.redis


async def get_broker(request: Request) -> redis.Redis:
    """A client of the broker's Redis, which holds the queues (maybe the job store's)."""
    return request.app.state.broker_redis


async def get_jobs(request: Request) -> JobStore:
    return request.app.state.jobs


async def get_idempotency(request: Request) -> IdempotencyStore:
    return request.app.state.idempotency


async def get_batches(request: Request) -> BatchStore:
    return request.app.state.batches


async def get_webhooks(request: Request) -> Webhooks:
    return request.app.state.webhooks


async def get_limits(request: Request) -> TenantLimits:
    return request.app.state.limits


async def get_keys(request: Request) -> KeyRegistry:
    return request.app.state.keys


async def get_artifacts(request: Request) -> ArtifactStore:
    return request.app.state.artifacts


async def get_metrics(request: Request) -> MetricsStore:
    return request.app.state.metrics


async def get_workers(request: Request) -> WorkerRegistry:
    return request.app.state.workers


async def get_queue(request: Request) -> JobQueue:
    return request.app.state.queue


async def get_webhook_networks(request: Request) -> list[Network]:
    """The networks that webhook URLs may point into besides public addresses."""
    return request.app.state.webhook_networks


async def get_base_url(request: Request) -> str:
    """The API's address in hrefs: ``GD_PUBLIC_URL``, or the one this request was sent to."""
    return request.app.state.settings.public_url or str(request.base_url).rstrip("/")


SettingsDep = Annotated[Settings, Depends(get_app_settings)]
BaseUrlDep = Annotated[str, Depends(get_base_url)]
RedisDep = Annotated[redis.Redis, Depends(get_redis)]
BrokerDep = Annotated[redis.Redis, Depends(get_broker)]
JobStoreDep = Annotated[JobStore, Depends(get_jobs)]
IdempotencyDep = Annotated[IdempotencyStore, Depends(get_idempotency)]
LimitsDep = Annotated[TenantLimits, Depends(get_limits)]
WebhooksDep = Annotated[Webhooks, Depends(get_webhooks)]
BatchesDep = Annotated[BatchStore, Depends(get_batches)]
KeysDep = Annotated[KeyRegistry, Depends(get_keys)]
ArtifactsDep = Annotated[ArtifactStore, Depends(get_artifacts)]
MetricsDep = Annotated[MetricsStore, Depends(get_metrics)]
WorkersDep = Annotated[WorkerRegistry, Depends(get_workers)]
QueueDep = Annotated[JobQueue, Depends(get_queue)]
WebhookNetworksDep = Annotated[list[Network], Depends(get_webhook_networks)]

bearer = HTTPBearer(auto_error=False, description="An API key: `Authorization: Bearer <key>`.")


async def authenticate(
    keys: KeysDep, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]
) -> Principal:
    """The principal of the request's API key; 401 without a valid one. A configured key costs
    no trip to the thread pool; a key kept in Redis is looked up there."""
    challenge = {"WWW-Authenticate": 'Bearer realm="garment-digitizer"'}
    if credentials is None:
        raise ProblemError(401, "unauthenticated", "send an API key as `Authorization: Bearer <key>`", challenge)
    principal = keys.lookup_configured(credentials.credentials)
    if principal is None:
        principal = await run_in_threadpool(keys.lookup, credentials.credentials)
    if principal is None:
        raise ProblemError(
            401,
            "invalid-api-key",
            "the API key is not known (or was revoked)",
            {"WWW-Authenticate": challenge["WWW-Authenticate"] + ', error="invalid_token"'},
        )
    return principal


PrincipalDep = Annotated[Principal, Depends(authenticate)]


async def require_admin(principal: PrincipalDep) -> Principal:
    """The request's principal if its key is an admin key; 403 otherwise."""
    if not principal.admin:
        raise ProblemError(403, "forbidden", "this needs an admin API key")
    return principal


AdminDep = Annotated[Principal, Depends(require_admin)]
