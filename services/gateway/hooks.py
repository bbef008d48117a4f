"""The tenant's webhook settings (``/v1/webhooks``): the signing secret, its rotation with an
overlap, a test event, and re-enabling a URL that answered 410."""

from datetime import UTC, datetime
from typing import Any

from fastapi import APIRouter, Depends

from api_schemas.jobs import Problem
from api_schemas.webhooks import WebhookSecret, WebhookTarget, WebhookTestResult
from services.gateway.deps import PrincipalDep, WebhooksDep, authenticate
from services.webhooks.secrets import Secrets

router = APIRouter(prefix="/v1/webhooks", tags=["webhooks"], dependencies=[Depends(authenticate)])
PROBLEMS: dict[int | str, dict[str, Any]] = {code: {"model": Problem} for code in (400, 401, 422)}


def _public(secrets: Secrets) -> WebhookSecret:
    until = secrets.previous_until_ms
    return WebhookSecret(
        secret=secrets.current,
        previous_valid_until=None if until is None else datetime.fromtimestamp(until / 1000, tz=UTC),
    )


@router.get("/secret", response_model=WebhookSecret, operation_id="getWebhookSecret", responses=PROBLEMS)
def get_secret(principal: PrincipalDep, webhooks: WebhooksDep) -> WebhookSecret:
    """The secret that signs your events (Standard Webhooks, `whsec_...`)."""
    return _public(webhooks.secrets.secrets(principal.tenant))


@router.post("/secret/rotate", response_model=WebhookSecret, operation_id="rotateWebhookSecret", responses=PROBLEMS)
def rotate_secret(principal: PrincipalDep, webhooks: WebhooksDep) -> WebhookSecret:
    """A new secret; the previous one keeps signing (a second signature) for a day."""
    return _public(webhooks.secrets.rotate(principal.tenant))


@router.post("/test", response_model=WebhookTestResult, operation_id="testWebhook", responses=PROBLEMS)
def send_test(target: WebhookTarget, principal: PrincipalDep, webhooks: WebhooksDep) -> WebhookTestResult:
    """Send a signed `webhook.test` event to `url` now and say what it answered (the address
    guard and the deadline of real events apply)."""
    status_code, error, duration = webhooks.send_test(principal.tenant, str(target.url))
    return WebhookTestResult(
        delivered=error is None, status_code=status_code, error=error, duration_ms=round(duration, 1)
    )


@router.post("/enable", operation_id="enableWebhook", status_code=204, responses=PROBLEMS)
def enable(target: WebhookTarget, principal: PrincipalDep, webhooks: WebhooksDep) -> None:
    """Let a URL that answered `410 Gone` (and so gets no events) receive events again."""
    webhooks.enable(principal.tenant, str(target.url))
