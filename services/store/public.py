"""The API's view of a stored job (used by the gateway and for webhook payloads)."""

from datetime import UTC, datetime

from api_schemas.jobs import Artifact, JobError, JobGarment, JobPublic, JobResult, WebhookAttempt, WebhookStatus
from services.store.jobs import JobRecord


def _time(ms: int | None) -> datetime | None:
    return None if ms is None else datetime.fromtimestamp(ms / 1000, tz=UTC)


def public(record: JobRecord) -> JobPublic:
    """The API's view of a stored job."""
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
        created_at=_time(record.created_at),
        updated_at=_time(record.updated_at),
        started_at=_time(record.started_at),
        finished_at=_time(record.finished_at),
        error=JobError(**record.error) if record.error else None,
        result=JobResult(**record.result) if record.result else None,
        artifacts=[Artifact(**a, href=f"/v1/jobs/{record.id}/artifacts/{a['name']}") for a in record.artifacts],
        webhook=_webhook(record.webhook) if record.webhook else None,
    )


def _webhook(state: dict) -> WebhookStatus:
    attempts = [WebhookAttempt(**(a | {"at": _time(a["at"])})) for a in state["attempts"]]
    return WebhookStatus(
        event=state["event"],
        state=state["state"],
        attempts=attempts,
        next_attempt_at=_time(state.get("next_attempt_at")),
    )
