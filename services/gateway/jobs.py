"""The Job API v1: create, read, list and cancel jobs, download their artifacts."""

import hashlib
import json
import logging
from datetime import UTC, datetime
from typing import Annotated, Any

import redis
from fastapi import APIRouter, Depends, File, Form, Header, Path, Query, Request, Response, UploadFile
from fastapi.responses import StreamingResponse
from pydantic import ValidationError

from api_schemas.jobs import (
    DEFAULT_CONTENT_TYPE,
    OUTPUT_CONTENT_TYPES,
    ArtifactEntry,
    AvatarBody,
    BackStrategy,
    FieldError,
    InpaintMethod,
    InputArtifact,
    IsoDateTime,
    JobCreate,
    JobError,
    JobGarment,
    JobList,
    JobPublic,
    JobStatus,
    Problem,
)
from services.formats import CONTENT_TYPES
from services.gateway.apikeys import Principal, check_tenant
from services.gateway.deps import (
    ArtifactsDep,
    BaseUrlDep,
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
from services.gateway.events import job_ended
from services.gateway.problems import ProblemError, validation_problem
from services.gateway.queue import QueueUnavailable
from services.gateway.ranges import Unsatisfiable, byte_range, etag, matches
from services.gateway.uploads import inspect_image
from services.logs import current_job
from services.settings import Settings
from services.store.artifacts import ArtifactNotFound, ArtifactStore
from services.store.idempotency import MAX_KEY_LENGTH, IdempotencyStore
from services.store.ids import ID_PATTERN, is_job_id
from services.store.jobs import JobRecord, JobStore
from services.store.limits import TenantLimits, Verdict
from services.store.public import public
from services.webhooks.addresses import BlockedTarget, Network, UnresolvedTarget, check_target
from workers.queues import priority

log = logging.getLogger(__name__)


async def job_context(request: Request) -> None:
    """Tag the request's log records with the job of its path. Async, so that it runs in the
    request's own context, which the endpoint's worker thread copies."""
    current_job.set(request.path_params.get("job_id"))


router = APIRouter(prefix="/v1/jobs", tags=["jobs"], dependencies=[Depends(authenticate), Depends(job_context)])
# What an artifact download may be: the photos' formats, the outputs' types, the fallback.
ARTIFACT_MEDIA_TYPES = sorted({*CONTENT_TYPES.values(), *OUTPUT_CONTENT_TYPES.values(), DEFAULT_CONTENT_TYPE})
# The pattern is documented, not enforced: an id that cannot exist is a 404, like a missing one.
JobId = Annotated[
    str,
    Path(
        description="The job's id (26 characters, Crockford base32).", json_schema_extra={"pattern": ID_PATTERN.pattern}
    ),
]


def _problems(*codes: int) -> dict:
    return {code: {"model": Problem} for code in codes}


def _poll_headers(settings: Settings, record: JobRecord, response: Response) -> None:
    if not record.status.terminal:
        response.headers["Retry-After"] = str(settings.retry_after_s)


def load_job(jobs: JobStore, job_id: str, principal: Principal) -> JobRecord:
    """The job if the principal may see it; another tenant's job is reported as missing."""
    record = jobs.get(job_id) if is_job_id(job_id) else None
    if record is None or not (principal.admin or record.tenant == principal.tenant):
        raise ProblemError(404, "job-not-found", f"there is no job {job_id!r}")
    return record


def _fingerprint(form: JobCreate, files: dict[InputArtifact, bytes]) -> str:
    """What makes two requests "the same" for an idempotency key (files by form field)."""
    parts = {
        "form": form.model_dump(mode="json"),
        "files": {kind.name: hashlib.sha256(data).hexdigest() for kind, data in files.items()},
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


@router.post(
    "",
    status_code=202,
    response_model=JobPublic,
    operation_id="createJob",
    summary="Submit a photo for digitization",
    responses=_problems(400, 401, 409, 413, 415, 422, 429, 503),
)
def create_job(
    response: Response,
    principal: PrincipalDep,
    settings: SettingsDep,
    limits: LimitsDep,
    jobs: JobStoreDep,
    artifacts: ArtifactsDep,
    queue: QueueDep,
    idempotency: IdempotencyDep,
    networks: WebhookNetworksDep,
    base: BaseUrlDep,
    image: Annotated[
        UploadFile | None, File(description="The photo: JPEG, PNG or WebP (by content); or give `image_url`.")
    ] = None,
    image_url: Annotated[
        str | None, Form(description="The photo's https URL, fetched by the worker (instead of `image`).")
    ] = None,
    back_image: Annotated[UploadFile | None, File(description="Optional back view of the garment.")] = None,
    back_image_url: Annotated[
        str | None, Form(description="The back view's https URL, fetched by the worker (instead of `back_image`).")
    ] = None,
    garment: Annotated[JobGarment, Form()] = JobGarment.auto,
    webhook_url: Annotated[str | None, Form(description="https URL called when the job ends.")] = None,
    metadata: Annotated[
        str | None, Form(description="A JSON object stored with the job.", examples=['{"sku": "TS-1042"}'])
    ] = None,
    body: Annotated[AvatarBody, Form(description="The avatar body preset of `outfit.glb`.")] = "default",
    atlas_size: Annotated[int, Form(description="The atlas' side in pixels: 256, 512, 1024 or 2048.")] = 1024,
    inpaint: Annotated[InpaintMethod, Form(description="How hidden texels are filled.")] = "auto",
    back: Annotated[BackStrategy, Form(description="The back panels without a back photo.")] = "plain",
    idempotency_key: Annotated[
        str | None,
        Header(min_length=1, max_length=MAX_KEY_LENGTH, description="Same key and payload: the same job."),
    ] = None,
) -> JobPublic:
    """Queue a digitization. Answers `202` with the job, `Location` (where to poll) and
    `Retry-After` (how long to wait before polling); `429` past the tenant's rate limit or
    queued-jobs cap (`RateLimit` and `RateLimit-Policy` give the quota left)."""
    waiting = admit(limits, principal.tenant, response).queued
    options = {"body": body, "atlas_size": atlas_size, "inpaint": inpaint, "back": back}
    form = _form(garment, webhook_url, metadata, networks, options, image_url, back_image_url)
    if (image is None) == (form.image_url is None):
        raise ProblemError(
            422,
            "validation-error",
            "send the photo as `image` (a file) or as `image_url`, one of them",
            errors=[FieldError(loc=["image"], msg="give one of image and image_url")],
        )
    if back_image is not None and form.back_image_url is not None:
        raise ProblemError(
            422,
            "validation-error",
            "send the back photo as `back_image` or as `back_image_url`, not both",
            errors=[FieldError(loc=["back_image"], msg="give one of back_image and back_image_url")],
        )
    files = {InputArtifact.image: image.file.read()} if image is not None else {}
    if back_image is not None:
        files[InputArtifact.back_image] = back_image.file.read()
    infos = {
        kind: inspect_image(data, kind.name, settings.max_pixels, settings.min_side) for kind, data in files.items()
    }
    record = jobs.new_record(
        principal.tenant,
        form.garment.value,
        metadata=form.metadata,
        options=form.options,
        webhook_url=str(form.webhook_url) if form.webhook_url else None,
        image_url=str(form.image_url) if form.image_url else None,
        back_image_url=str(form.back_image_url) if form.back_image_url else None,
        artifacts=[
            ArtifactEntry(name=kind, content_type=infos[kind].content_type, size=len(data))
            for kind, data in files.items()
        ],
        dispatched=False,
    )
    current_job.set(record.id)
    if idempotency_key is not None:
        fingerprint = _fingerprint(form, files)
        replayed = _claim(jobs, idempotency, principal.tenant, idempotency_key, fingerprint, record.id)
        if replayed is not None:
            return _accepted(settings, response, replayed, base, replayed=True)
    try:
        for kind, data in files.items():
            artifacts.put(record.id, kind, data)
        jobs.create(record)
        queue.enqueue(record.id, priority(None, waiting))
    except Exception as exc:
        # Nothing was accepted: a retry with the same key must not replay this failure, and the
        # photos go (a record written late by a frozen store is failed by the reaper).
        _forget(artifacts, idempotency, record.id, principal.tenant, idempotency_key)
        if isinstance(exc, OSError):  # the artifact store (a folder or a bucket) refused the photo
            log.error("could not store the photos of job %s: %s", record.id, exc)
            raise ProblemError(
                503, "storage-unavailable", "the artifact storage is unavailable; retry later", {"Retry-After": "5"}
            ) from None
        if not isinstance(exc, QueueUnavailable):
            raise
        log.error("could not queue job %s: %s", record.id, exc)
        error = JobError(code="queue-unavailable", detail="the job could not be queued")
        jobs.finish(record.id, JobStatus.failed, error=error)
        raise ProblemError(
            503, "queue-unavailable", "the job queue is unavailable; retry later", {"Retry-After": "5"}
        ) from None
    try:  # the job is queued whatever these answer: the reaper checks the queue before a phantom
        record = jobs.mark_dispatched(record.id) or record
        if idempotency_key is not None:
            idempotency.confirm(principal.tenant, idempotency_key)
    except redis.RedisError as exc:
        log.warning("job %s queued but not marked so: %s", record.id, exc)
    log.info("job %s queued (garment %s, tenant %s)", record.id, record.garment, record.tenant)
    return _accepted(settings, response, record, base, replayed=False)


def _forget(artifacts: ArtifactStore, idempotency: IdempotencyStore, job_id: str, tenant: str, key: str | None) -> None:
    """Undo what a refused submission wrote, as far as the stores answer (best effort: the
    answer to the client is the submission's own error)."""
    try:
        artifacts.delete_job(job_id)
    except OSError as exc:
        log.warning("could not delete the photos of refused job %s: %s", job_id, exc)
    if key is not None:
        try:
            idempotency.release(tenant, key)
        except redis.RedisError as exc:  # the claim then expires by itself (PENDING_TTL_S)
            log.warning("could not release the idempotency key of refused job %s: %s", job_id, exc)


def admit(limits: TenantLimits, tenant: str, response: Response, jobs: int = 1) -> Verdict:
    """Count the submission (of ``jobs`` jobs) against the tenant's limits; raise a 429 problem
    past them. The verdict says how many of the tenant's jobs wait already."""
    verdict = limits.admit(tenant, jobs)
    headers = verdict.headers(limits.quota, limits.window_s)
    if verdict.reason == "rate":
        detail = f"more than {limits.quota} jobs in {limits.window_s} s; retry in {verdict.reset_s} s"
        raise ProblemError(429, "rate-limited", detail, {**headers, "Retry-After": str(verdict.reset_s)})
    if verdict.reason == "queue":
        detail = f"{verdict.queued} of your jobs are waiting, the most allowed is {limits.max_queued}; retry later"
        raise ProblemError(429, "too-many-queued-jobs", detail, {**headers, "Retry-After": "30"})
    response.headers.update(headers)
    return verdict


def _form(
    garment: JobGarment,
    webhook_url: str | None,
    metadata: str | None,
    networks: list[Network],
    options: dict[str, Any],
    image_url: str | None = None,
    back_image_url: str | None = None,
) -> JobCreate:
    """The validated form fields; the webhook URL must pass the address guard now, not when
    the job ends."""
    try:
        form = JobCreate.model_validate(
            {
                "garment": garment,
                "webhook_url": webhook_url or None,
                "image_url": image_url or None,
                "back_image_url": back_image_url or None,
                "metadata": metadata,
                "options": options,
            }
        )
    except ValidationError as exc:
        # The options are form fields of their own: name them as the client sent them.
        errors = [e | {"loc": e["loc"][1:]} if e["loc"][:1] == ("options",) else e for e in exc.errors()]
        raise validation_problem(errors) from None
    urls = (("webhook_url", form.webhook_url), ("image_url", form.image_url), ("back_image_url", form.back_image_url))
    for field, url in urls:
        if url is None:
            continue
        try:
            check_target(str(url), networks)
        except (BlockedTarget, UnresolvedTarget) as exc:
            raise ProblemError(
                422,
                f"{field.replace('_', '-')}-not-allowed",
                f"{field}: {exc}",
                errors=[FieldError(loc=[field], msg=str(exc))],
            ) from None
    return form


def _claim(
    jobs: JobStore, idempotency: IdempotencyStore, tenant: str, key: str, fingerprint: str, job_id: str
) -> JobRecord | None:
    """Bind the Idempotency-Key to ``job_id``; the earlier job when the key replays a request."""
    claim = idempotency.claim(tenant, key, fingerprint, job_id)
    if claim.new:
        return None
    if not claim.same_request:
        raise ProblemError(
            422, "idempotency-key-reused", "this Idempotency-Key was used with a different request; use a new key"
        )
    existing = jobs.get(claim.job_id)
    if existing is None:
        raise ProblemError(
            409,
            "idempotency-key-in-flight",
            "a request with this Idempotency-Key is still being processed; retry later",
            {"Retry-After": "1"},
        )
    return existing


def _accepted(settings: Settings, response: Response, record: JobRecord, base: str, replayed: bool) -> JobPublic:
    response.headers["Location"] = f"/v1/jobs/{record.id}"
    response.headers["Retry-After"] = str(settings.retry_after_s)
    if replayed:
        response.headers["Idempotent-Replayed"] = "true"
    return public(record, base)


@router.get(
    "",
    response_model=JobList,
    operation_id="listJobs",
    summary="List jobs, newest first",
    responses=_problems(401, 403, 422),
)
def list_jobs(
    principal: PrincipalDep,
    jobs: JobStoreDep,
    base: BaseUrlDep,
    status: JobStatus | None = None,
    garment: JobGarment | None = None,
    created_after: Annotated[IsoDateTime | None, Query(description="Inclusive; ISO 8601 (UTC if no offset).")] = None,
    created_before: Annotated[IsoDateTime | None, Query(description="Exclusive; ISO 8601 (UTC if no offset).")] = None,
    tenant: Annotated[str | None, Query(description="Admin keys only: one tenant's jobs.")] = None,
    meta: Annotated[
        list[str] | None,
        Query(
            description="`field:value`, repeatable: jobs whose metadata field equals the value (as text).",
            examples=["sku:TS-1042"],
        ),
    ] = None,
    batch_id: Annotated[str | None, Query(description="Only the jobs of this batch.")] = None,
    cursor: Annotated[str | None, Query(description="`next_cursor` of the previous page.")] = None,
    limit: Annotated[int, Query(ge=1, le=100)] = 20,
) -> JobList:
    """A page of the tenant's jobs (every tenant's for an admin key), with filters. A metadata
    search reads the jobs in order: a page may come back short, with a cursor to go on."""
    scope = listing_scope(principal, tenant, cursor, "jobs")
    fields = {}
    for term in meta or []:
        field, sep, value = term.partition(":")
        if not sep or not field:
            raise ProblemError(422, "validation-error", f"meta must be field:value, not {term!r}")
        fields[field] = value
    page = jobs.list(
        scope,
        metadata=fields or None,
        batch_id=batch_id,
        status=status,
        garment=garment.value if garment else None,
        created_after_ms=_ms(created_after),
        created_before_ms=_ms(created_before),
        cursor=cursor,
        limit=limit,
    )
    return JobList(items=[public(r, base) for r in page.items], next_cursor=page.next_cursor)


def listing_scope(principal: Principal, tenant: str | None, cursor: str | None, what: str) -> str | None:
    """Whose ``what`` (jobs, batches) a listing shows: the key's tenant's, or for an admin key
    ``tenant``'s or (None) everyone's; refuses another tenant for other keys, a malformed
    tenant and a cursor this API did not give."""
    if tenant is not None and not principal.admin and tenant != principal.tenant:
        raise ProblemError(403, "forbidden", f"only an admin key can list another tenant's {what}")
    if tenant is not None:
        try:
            check_tenant(tenant)
        except ValueError as exc:
            raise ProblemError(422, "validation-error", str(exc)) from None
    if cursor is not None and not is_job_id(cursor):
        raise ProblemError(422, "invalid-cursor", "cursor is not one this API returned")
    return tenant if principal.admin else principal.tenant


def _ms(moment: datetime | None) -> int | None:
    if moment is None:
        return None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=UTC)
    return max(0, int(moment.timestamp() * 1000))


@router.get(
    "/{job_id}", response_model=JobPublic, operation_id="getJob", summary="Read a job", responses=_problems(401, 404)
)
def get_job(
    response: Response,
    job_id: JobId,
    principal: PrincipalDep,
    jobs: JobStoreDep,
    settings: SettingsDep,
    base: BaseUrlDep,
) -> Response:
    """The job's status, stage and progress; its result and artifacts once it succeeded."""
    record = load_job(jobs, job_id, principal)
    _poll_headers(settings, record, response)
    # The endpoint clients poll: serialized here, once, rather than by FastAPI, which would
    # validate the model again against ``response_model`` (in a second trip to the thread pool).
    body = public(record, base).model_dump_json()
    return Response(body, media_type="application/json", headers=dict(response.headers))


@router.post(
    "/{job_id}/cancel",
    response_model=JobPublic,
    operation_id="cancelJob",
    summary="Cancel a job",
    responses={
        202: {"model": JobPublic, "description": "A running job will stop at its next stage."},
        **_problems(401, 404, 409),
    },
)
def cancel_job(
    response: Response,
    job_id: JobId,
    principal: PrincipalDep,
    jobs: JobStoreDep,
    settings: SettingsDep,
    webhooks: WebhooksDep,
    queue: QueueDep,
    base: BaseUrlDep,
) -> JobPublic:
    """A queued job is canceled at once (200); a running one stops at its next stage (202).
    A job that already succeeded or failed answers 409. A job with a `webhook_url` gets a
    `job.canceled` event once it is canceled."""
    record = load_job(jobs, job_id, principal)
    if record.status in (JobStatus.succeeded, JobStatus.failed):
        raise ProblemError(
            409, "job-finished", f"job {job_id} has already {record.status.value}; there is nothing to cancel"
        )
    record = jobs.request_cancel(job_id) or record
    if record.status == JobStatus.canceled:
        job_ended(webhooks, queue, record)
        record = jobs.get(job_id) or record
    if record.status == JobStatus.running:
        response.status_code = 202
        _poll_headers(settings, record, response)
    return public(record, base)


@router.post(
    "/{job_id}/retry",
    status_code=202,
    response_model=JobPublic,
    operation_id="retryJob",
    summary="Run a failed or canceled job again",
    responses=_problems(401, 404, 409, 429, 503),
)
def retry_job(
    response: Response,
    job_id: JobId,
    principal: PrincipalDep,
    settings: SettingsDep,
    limits: LimitsDep,
    jobs: JobStoreDep,
    artifacts: ArtifactsDep,
    queue: QueueDep,
    base: BaseUrlDep,
) -> JobPublic:
    """A new job with the same photos (copied), garment, options, metadata and webhook, and
    `retry_of` naming this one; answers 202 like `POST /v1/jobs`. A job that succeeded, has not
    ended or was deleted answers 409."""
    old = load_job(jobs, job_id, principal)
    if old.status not in (JobStatus.failed, JobStatus.canceled) or old.deleted_at is not None:
        state = "was deleted" if old.deleted_at is not None else f"is {old.status.value}"
        raise ProblemError(409, "job-not-retryable", f"job {job_id} {state}; only failed or canceled jobs are retried")
    waiting = admit(limits, old.tenant, response).queued
    inputs = [a for a in old.artifacts if a.name in set(InputArtifact)]
    record = jobs.new_record(
        old.tenant,
        old.garment,
        metadata=old.metadata,
        options=old.options,
        webhook_url=old.webhook_url,
        image_url=old.image_url,
        back_image_url=old.back_image_url,
        artifacts=inputs,
        retry_of=old.id,
        dispatched=False,
    )
    try:
        for entry in inputs:
            artifacts.put(record.id, entry.name, artifacts.read(old.id, entry.name))
        jobs.create(record)
        queue.enqueue(record.id, priority(None, waiting))
    except (OSError, ArtifactNotFound, QueueUnavailable) as exc:
        artifacts.delete_job(record.id)
        if jobs.get(record.id) is not None:
            jobs.finish(record.id, JobStatus.failed, error=JobError(code="queue-unavailable", detail="not queued"))
        log.error("could not retry job %s: %s", job_id, exc)
        raise ProblemError(503, "retry-unavailable", f"the retry could not be queued ({exc}); retry later") from None
    record = jobs.mark_dispatched(record.id) or record
    log.info("job %s retries job %s", record.id, job_id)
    return _accepted(settings, response, record, base, replayed=False)


@router.post(
    "/{job_id}/webhook/redeliver",
    status_code=202,
    response_model=JobPublic,
    operation_id="redeliverWebhook",
    summary="Send a job's webhook event again",
    responses=_problems(401, 404, 409),
)
def redeliver_webhook(
    job_id: JobId, principal: PrincipalDep, jobs: JobStoreDep, webhooks: WebhooksDep, queue: QueueDep, base: BaseUrlDep
) -> JobPublic:
    """The ended job's event goes out again, with a fresh set of retries, whatever became of
    the earlier delivery; a URL disabled by a 410 is enabled again. 409 when the job has no
    webhook or has not ended."""
    record = load_job(jobs, job_id, principal)
    if not webhooks.redeliver(job_id):
        why = "has no webhook_url" if not record.webhook_url else f"is {record.status.value}"
        raise ProblemError(409, "no-webhook-event", f"job {job_id} {why}: there is no event to send")
    try:
        queue.enqueue_webhook(job_id)
    except QueueUnavailable as exc:  # planned: the scheduler queues it once its lease ends
        log.warning("the redelivery of job %s waits for the scheduler: %s", job_id, exc)
    return public(jobs.get(job_id) or record, base)


@router.delete(
    "/{job_id}",
    response_model=JobPublic,
    operation_id="deleteJob",
    summary="Delete a job's photos and outputs",
    responses=_problems(401, 404, 409, 503),
)
def delete_job(
    job_id: JobId,
    principal: PrincipalDep,
    jobs: JobStoreDep,
    artifacts: ArtifactsDep,
    webhooks: WebhooksDep,
    queue: QueueDep,
    base: BaseUrlDep,
) -> JobPublic:
    """Delete the job's photos, outputs, metadata and webhook URL, leaving a tombstone (its id,
    status, times and error, with `deleted_at`) until the retention period ends. A queued job is
    canceled first; a running one answers 409 (cancel it, then delete it once it has stopped).
    Deleting again answers the tombstone."""
    record = load_job(jobs, job_id, principal)
    # The record first: a queued job is canceled before its photos go, so no worker starts it.
    after = jobs.tombstone(job_id) or record
    if after.status == JobStatus.running:
        raise ProblemError(409, "job-running", f"job {job_id} is running; cancel it and delete it once it has stopped")
    try:
        artifacts.delete_job(job_id)
    except OSError as exc:  # the tombstone stands; deleting again deletes the files
        log.error("could not delete the files of job %s: %s", job_id, exc)
        raise ProblemError(
            503, "storage-unavailable", "the artifact storage is unavailable; retry later", {"Retry-After": "5"}
        ) from None
    if not record.status.terminal and after.batch_id:  # it ended here: its batch may be complete
        job_ended(webhooks, queue, after)
    log.info("job %s deleted (tenant %s)", job_id, record.tenant)
    return public(after, base)


ARTIFACT_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "content": {media_type: {} for media_type in ARTIFACT_MEDIA_TYPES},
        "description": "The file.",
        "headers": {
            "ETag": {"schema": {"type": "string"}, "description": "Send as If-None-Match to revalidate."},
            "Accept-Ranges": {"schema": {"type": "string"}, "description": "`bytes`"},
        },
    },
    206: {"description": "The bytes that `Range` asked for (one range)."},
    304: {"description": "Not modified: `If-None-Match` names this artifact's ETag."},
    **_problems(401, 404, 416),
}


@router.get(
    "/{job_id}/artifacts/{name}",
    operation_id="getArtifact",
    summary="Download an artifact",
    response_class=StreamingResponse,
    responses=ARTIFACT_RESPONSES,
)
@router.head(
    "/{job_id}/artifacts/{name}",
    operation_id="headArtifact",
    summary="An artifact's size, type and ETag",
    response_class=StreamingResponse,
    responses=ARTIFACT_RESPONSES,
)
def get_artifact(
    request: Request,
    job_id: JobId,
    name: str,
    principal: PrincipalDep,
    jobs: JobStoreDep,
    artifacts: ArtifactsDep,
    range_: Annotated[str | None, Header(alias="Range")] = None,
    if_none_match: Annotated[str | None, Header()] = None,
) -> Response:
    """`atlas.png`, `garment.glb`, `outfit.glb`, `landmarks.json`, `overlay.png`, ... once
    the job succeeded; the inputs (`input_image`, `input_back_image`) from the start. `HEAD`,
    `If-None-Match` (304) and one byte `Range` (206) work as HTTP says."""
    record = load_job(jobs, job_id, principal)
    entry = next((a for a in record.artifacts if a.name == name), None)
    if entry is None:
        names = ", ".join(a.name for a in record.artifacts)
        raise ProblemError(404, "artifact-not-found", f"job {job_id} has no artifact {name!r} (it has: {names})")
    tag = etag(job_id, name, entry.size, record.created_at)
    headers = {"ETag": tag, "Accept-Ranges": "bytes", "Cache-Control": "private, max-age=3600"}
    if matches(if_none_match, tag):
        return Response(status_code=304, headers=headers)
    try:
        part = byte_range(range_, entry.size)
    except Unsatisfiable as exc:
        detail = f"{exc}: the artifact has {entry.size} bytes"
        raise ProblemError(416, "range-not-satisfiable", detail, {"Content-Range": f"bytes */{entry.size}"}) from None
    first, last = part or (0, entry.size - 1)
    status = 206 if part else 200
    headers["Content-Length"] = str(last - first + 1)
    if part:
        headers["Content-Range"] = f"bytes {first}-{last}/{entry.size}"
    if request.method == "HEAD":
        return Response(status_code=status, media_type=entry.content_type, headers=headers)
    try:
        _, chunks = artifacts.open(job_id, name, first, last if part else None)
    except ArtifactNotFound:
        raise ProblemError(404, "artifact-not-found", f"the artifact {name!r} of job {job_id} is gone") from None
    return StreamingResponse(chunks, status_code=status, media_type=entry.content_type, headers=headers)
