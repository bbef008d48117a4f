"""Catalog batches (``/v1/batches``): a JSON manifest of SKUs whose photos sit at URLs. Each item
becomes a job of today's kind (``image_url``, its garment, its metadata with the ``sku``); an item
whose URL the address guard refuses is reported in the batch and never fails the others. Progress
is read from the jobs themselves."""

import hashlib
import json
import logging
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Header, Path, Query, Response

from api_schemas.batches import BatchCreate, BatchList, BatchPublic, BatchResults
from api_schemas.jobs import FieldError, JobError, JobStatus, Problem
from services.gateway.apikeys import Principal
from services.gateway.deps import (
    BaseUrlDep,
    BatchesDep,
    IdempotencyDep,
    JobStoreDep,
    LimitsDep,
    PrincipalDep,
    QueueDep,
    SettingsDep,
    WebhookNetworksDep,
    WebhooksDep,
    authenticate,
)
from services.gateway.events import batch_progressed, job_ended
from services.gateway.exports import results, to_csv
from services.gateway.jobs import admit, listing_scope
from services.gateway.problems import ProblemError
from services.gateway.queue import QueueUnavailable
from services.store.batches import Batch, BatchStore
from services.store.idempotency import MAX_KEY_LENGTH
from services.store.ids import ID_PATTERN, is_job_id
from services.webhooks.addresses import BlockedTarget, UnresolvedTarget, check_target
from workers.queues import priority

log = logging.getLogger(__name__)
router = APIRouter(prefix="/v1/batches", tags=["batches"], dependencies=[Depends(authenticate)])
PROBLEMS: dict[int | str, dict[str, Any]] = {code: {"model": Problem} for code in (400, 401, 403, 404, 409, 422, 429)}
# The pattern is documented, not enforced: an id that cannot exist is a 404, like a missing one.
BatchId = Annotated[
    str,
    Path(
        description="The batch's id (26 characters, Crockford base32).",
        json_schema_extra={"pattern": ID_PATTERN.pattern},
    ),
]


def load_batch(batches: BatchStore, batch_id: str, principal: Principal) -> Batch:
    batch = batches.get(batch_id) if is_job_id(batch_id) else None
    if batch is None or not (principal.admin or batch.tenant == principal.tenant):
        raise ProblemError(404, "batch-not-found", f"there is no batch {batch_id!r}")
    return batch


@router.post("", status_code=202, response_model=BatchPublic, operation_id="createBatch", responses=PROBLEMS)
def create_batch(
    manifest: BatchCreate,
    response: Response,
    principal: PrincipalDep,
    settings: SettingsDep,
    limits: LimitsDep,
    jobs: JobStoreDep,
    batches: BatchesDep,
    queue: QueueDep,
    idempotency: IdempotencyDep,
    networks: WebhookNetworksDep,
    webhooks: WebhooksDep,
    idempotency_key: Annotated[str | None, Header(min_length=1, max_length=MAX_KEY_LENGTH)] = None,
) -> BatchPublic:
    """Queue one job per manifest item (at most 1000). Answers `202` with the batch, `Location`
    and `Retry-After`; items whose URL is refused are listed with their error and get no job.
    The batch counts as one submission against the tenant's rate limit; its jobs queue behind
    single jobs. A `webhook_url` gets each job's event and `batch.completed`."""
    waiting = admit(limits, principal.tenant, response, len(manifest.items)).queued
    fingerprint = hashlib.sha256(json.dumps(manifest.model_dump(mode="json"), sort_keys=True).encode()).hexdigest()
    if idempotency_key is not None:
        claim = idempotency.claim(principal.tenant, f"batch:{idempotency_key}", fingerprint, "pending")
        if not claim.new:
            if not claim.same_request:
                raise ProblemError(422, "idempotency-key-reused", "this Idempotency-Key was used with another manifest")
            earlier = batches.get(claim.job_id) if claim.job_id != "pending" else None
            if earlier is None:
                raise ProblemError(409, "idempotency-key-in-flight", "this batch is still being created; retry later")
            response.headers["Idempotent-Replayed"] = "true"
            return _accepted(settings.retry_after_s, response, batches, earlier)
    webhook_url = str(manifest.webhook_url) if manifest.webhook_url else None
    if webhook_url is not None:
        try:
            check_target(webhook_url, networks)
        except (BlockedTarget, UnresolvedTarget) as exc:
            raise ProblemError(
                422,
                "webhook-url-not-allowed",
                f"webhook_url: {exc}",
                errors=[FieldError(loc=["body", "webhook_url"], msg=str(exc))],
            ) from None
    batch_id = batches.new_id()
    items = []
    for entry in manifest.items:
        refused = None
        for field, url in (("image_url", entry.image_url), ("back_image_url", entry.back_image_url)):
            try:
                if url is not None:
                    check_target(url, networks)
            except (BlockedTarget, UnresolvedTarget) as exc:
                refused = refused or f"{field}: {exc}"
        if refused:
            items.append({"sku": entry.sku, "job_id": None, "error": refused})
            continue
        record = jobs.create(
            jobs.new_record(
                principal.tenant,
                entry.garment.value,
                image_url=entry.image_url,
                back_image_url=entry.back_image_url,
                metadata=entry.metadata | {"sku": entry.sku},
                webhook_url=webhook_url,
                batch_id=batch_id,
                dispatched=False,
            )
        )
        try:
            queue.enqueue(record.id, priority(batch_id, waiting))
            waiting += 1
            jobs.mark_dispatched(record.id)
        except QueueUnavailable:
            jobs.finish(record.id, JobStatus.failed, error=JobError(code="queue-unavailable", detail="not queued"))
        items.append({"sku": entry.sku, "job_id": record.id, "error": None})
    batch = batches.create(principal.tenant, items, webhook_url, batch_id)
    batch_progressed(webhooks, queue, batch.id)  # every item rejected, or failed to queue
    batch = batches.get(batch.id) or batch
    if idempotency_key is not None:
        idempotency.bind(principal.tenant, f"batch:{idempotency_key}", fingerprint, batch.id)
    log.info(
        "batch %s: %d items, %d jobs (tenant %s)",
        batch.id,
        len(items),
        sum(bool(i["job_id"]) for i in items),
        principal.tenant,
    )
    return _accepted(settings.retry_after_s, response, batches, batch)


def _accepted(retry_after_s: int, response: Response, batches: BatchStore, batch: Batch) -> BatchPublic:
    response.headers["Location"] = f"/v1/batches/{batch.id}"
    response.headers["Retry-After"] = str(retry_after_s)
    return batches.public(batch)


@router.get("", response_model=BatchList, operation_id="listBatches", responses=PROBLEMS)
def list_batches(
    principal: PrincipalDep,
    batches: BatchesDep,
    tenant: Annotated[str | None, Query(description="Admin keys only: one tenant's batches.")] = None,
    cursor: Annotated[str | None, Query(description="`next_cursor` of the previous page.")] = None,
    limit: Annotated[int, Query(ge=1, le=50)] = 20,
    items: Annotated[int, Query(ge=0, le=1000, description="Items shown of each batch (0: counts only).")] = 100,
    done: Annotated[bool | None, Query(description="Only the batches that are done (true) or not (false).")] = None,
) -> BatchList:
    """Your batches (every tenant's for an admin key), newest first, each with its counts and
    first `items` items."""
    scope = listing_scope(principal, tenant, cursor, "batches")
    page, next_cursor = batches.list(scope, cursor, limit)
    views = [batches.public(b, limit=items) for b in page]
    return BatchList(items=[v for v in views if done is None or v.done == done], next_cursor=next_cursor)


@router.get("/{batch_id}", response_model=BatchPublic, operation_id="getBatch", responses=PROBLEMS)
def get_batch(
    batch_id: BatchId,
    principal: PrincipalDep,
    batches: BatchesDep,
    cursor: Annotated[str | None, Query(description="`next_cursor` of the previous page of items.")] = None,
    limit: Annotated[int, Query(ge=0, le=1000, description="Items on the page (0: counts only).")] = 100,
) -> BatchPublic:
    """Counts by status, progress, and a page of the items with their jobs."""
    return batches.public(load_batch(batches, batch_id, principal), cursor, limit)


@router.post("/{batch_id}/cancel", response_model=BatchPublic, operation_id="cancelBatch", responses=PROBLEMS)
def cancel_batch(
    batch_id: BatchId,
    principal: PrincipalDep,
    batches: BatchesDep,
    jobs: JobStoreDep,
    webhooks: WebhooksDep,
    queue: QueueDep,
) -> BatchPublic:
    """Cancel every job of the batch that has not ended (queued ones at once, running ones at
    their next stage); each canceled job sends its `job.canceled`, and the batch its
    `batch.completed` once the last has ended."""
    batch = load_batch(batches, batch_id, principal)
    for item in batch.items:
        if item.get("job_id"):
            before = jobs.get(item["job_id"])
            record = jobs.request_cancel(item["job_id"])
            if before and record and before.status != record.status and record.status == JobStatus.canceled:
                job_ended(webhooks, queue, record)
    return batches.public(batches.get(batch.id) or batch)


@router.get(
    "/{batch_id}/results",
    response_model=BatchResults,
    operation_id="getBatchResults",
    responses={200: {"content": {"text/csv": {}}, "description": "JSON, or CSV with `format=csv`."}, **PROBLEMS},
)
def get_batch_results(
    batch_id: BatchId,
    principal: PrincipalDep,
    batches: BatchesDep,
    jobs: JobStoreDep,
    base: BaseUrlDep,
    format: Annotated[Literal["json", "csv"], Query(description="`csv` for a spreadsheet.")] = "json",
) -> Response:
    """Every item's outcome (sku -> status, error, artifact hrefs, quality figures), in manifest
    order; the CSV names the atlas, garment and outfit in their own columns and each quality
    figure as `<garment>.<figure>`."""
    batch = load_batch(batches, batch_id, principal)
    rows = results(jobs, batch, base)
    if format == "csv":
        headers = {"Content-Disposition": f'attachment; filename="batch-{batch.id}.csv"'}
        return Response(to_csv(rows), media_type="text/csv; charset=utf-8", headers=headers)
    body = BatchResults(batch_id=batch.id, done=batches.ended(batch) == len(batch.items), items=rows)
    return Response(body.model_dump_json(), media_type="application/json")
