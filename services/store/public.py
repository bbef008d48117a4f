"""The API's view of a stored job (used by the gateway and for webhook payloads)."""

from datetime import UTC, datetime

from api_schemas.jobs import Artifact, JobGarment, JobPublic, WebhookAttempt, WebhookStatus
from services.store.jobs import JobRecord, WebhookState


def _time(ms: int) -> datetime:
    return datetime.fromtimestamp(ms / 1000, tz=UTC)


def _maybe_time(ms: int | None) -> datetime | None:
    return None if ms is None else _time(ms)


def public(record: JobRecord, base_url: str = "") -> JobPublic:
    """The API's view of a stored job; artifact hrefs under ``base_url`` (no trailing slash;
    empty: paths)."""
    return JobPublic(
        id=record.id,
        tenant=record.tenant,
        status=record.status,
        garment=JobGarment(record.garment),
        stage=record.stage,
        progress=record.progress,
        attempts=record.attempts,
        cancel_requested=record.cancel_requested,
        metadata=record.metadata,
        webhook_url=record.webhook_url,
        image_url=record.image_url,
        back_image_url=record.back_image_url,
        created_at=_time(record.created_at),
        updated_at=_time(record.updated_at),
        started_at=_maybe_time(record.started_at),
        finished_at=_maybe_time(record.finished_at),
        error=record.error,
        result=record.result,
        artifacts=[
            Artifact(**entry.model_dump(), href=f"{base_url}/v1/jobs/{record.id}/artifacts/{entry.name}")
            for entry in record.artifacts
        ],
        webhook=webhook_status(record.webhook) if record.webhook else None,
        options=record.options,
        deleted_at=_maybe_time(record.deleted_at),
        batch_id=record.batch_id,
        retry_of=record.retry_of,
    )


def webhook_status(webhook: WebhookState) -> WebhookStatus:
    """The API's view of a job's or a batch's event delivery."""
    return WebhookStatus(
        event=webhook.event,
        state=webhook.state,
        attempts=[
            WebhookAttempt(at=_time(a.at), status_code=a.status_code, error=a.error, duration_ms=a.duration_ms)
            for a in webhook.attempts
        ],
        next_attempt_at=_maybe_time(webhook.next_attempt_at),
    )
