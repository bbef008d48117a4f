"""The events we send, as the OpenAPI document's ``webhooks``: what a receiver gets and how it
is signed (the Standard Webhooks headers) and retried. Documentation only: nothing is served."""

from typing import Annotated

from fastapi import FastAPI, Header

from api_schemas.batches import BatchEvent
from api_schemas.jobs import JobEvent

SIGNED = (
    "Signed with the Standard Webhooks headers: `webhook-id` (the same on every retry), "
    "`webhook-timestamp`, `webhook-signature` (`v1,` + base64 HMAC-SHA256 of `id.timestamp.body` "
    "with your `whsec_` secret, `GET /v1/webhooks/secret`; two during a rotation). Answer 2xx; "
    "anything else, or no answer within 14 s, is retried with backoff; 410 stops the events to "
    "that URL (`POST /v1/webhooks/enable`)."
)
Id = Annotated[str, Header(alias="webhook-id")]
Timestamp = Annotated[str, Header(alias="webhook-timestamp")]
Signature = Annotated[str, Header(alias="webhook-signature")]


def install(app: FastAPI) -> None:
    for event in ("job.succeeded", "job.failed", "job.canceled"):

        def job_event(body: JobEvent, webhook_id: Id, webhook_timestamp: Timestamp, webhook_signature: Signature):
            pass

        job_event.__doc__ = f"A job {event.split('.')[1]}: the job in `data`. {SIGNED}"
        app.webhooks.post(event, operation_id=event.replace(".", "_"), status_code=204)(job_event)

    def batch_completed(body: BatchEvent, webhook_id: Id, webhook_timestamp: Timestamp, webhook_signature: Signature):
        pass

    batch_completed.__doc__ = f"The last job of a batch has ended: the counts in `data`. {SIGNED}"
    app.webhooks.post("batch.completed", operation_id="batch_completed", status_code=204)(batch_completed)
