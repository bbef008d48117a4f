"""Job records in Redis: ours, not Celery's result backend.

Layout (every key starts with the configured prefix, ``gd:`` by default):

- ``job:<id>``: a hash, one field per attribute (JSON for the structured ones); it expires
  ``retention`` seconds after the job was created.
- listing indexes, sorted sets whose members are job ids, all with score 0 so that Redis
  orders them lexically, which is creation order (see ``services.store.ids``):
  ``idx:all``, ``idx:status:<s>``, ``idx:garment:<g>`` and the same under ``idx:t:<tenant>:``.
  Entries older than the retention are trimmed whenever an index is read.

Status changes go through optimistic transactions (WATCH/MULTI), so a cancel racing a worker
never resurrects a finished job.
"""

import json
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import redis
from pydantic import BaseModel, Field
from redis.typing import EncodableT, FieldT

from api_schemas.jobs import ArtifactEntry, DeliveryState, JobError, JobOptions, JobResult, JobStatus, WebhookEvent
from services.store.connection import as_text
from services.store.ids import id_time_ms, lowest_id, new_id

JSON_FIELDS = ("metadata", "error", "result", "artifacts", "webhook", "options")
SCAN_BUDGET = 1000  # index entries one listing call may read past the filters


def now_ms() -> int:
    """The time now in milliseconds since the epoch, as the records keep times."""
    return int(time.time() * 1000)


class WebhookAttemptEntry(BaseModel):
    """One delivery attempt as the record keeps it; ``at`` in milliseconds since the epoch."""

    at: int
    status_code: int | None = None  # none when the endpoint could not be reached
    error: str | None = None
    duration_ms: float


class WebhookState(BaseModel):
    """The delivery of the job's event, planned when the job ends; times in milliseconds."""

    event: WebhookEvent
    state: DeliveryState = DeliveryState.pending
    attempts: list[WebhookAttemptEntry] = Field(default_factory=list)
    next_attempt_at: int | None = None
    redelivered_after: int = 0  # attempts before the last redelivery: the cap counts the rest


class JobRecord(BaseModel):
    """Everything the store keeps about a job; times in milliseconds since the epoch. The
    structured fields are stored as JSON with the keys of their models."""

    id: str
    tenant: str
    status: JobStatus = JobStatus.queued
    garment: str = "auto"
    stage: str | None = None
    progress: float = 0.0
    attempts: int = 0
    cancel_requested: bool = False
    metadata: dict[str, Any] = Field(default_factory=dict)
    webhook_url: str | None = None
    image_url: str | None = None  # the photo's address, for the worker to fetch
    back_image_url: str | None = None  # the back photo's, likewise
    options: JobOptions = Field(default_factory=JobOptions)
    created_at: int
    updated_at: int
    started_at: int | None = None
    finished_at: int | None = None
    error: JobError | None = None
    result: JobResult | None = None
    # The inputs from the start, the outputs once it succeeded.
    artifacts: list[ArtifactEntry] = Field(default_factory=list)
    webhook: WebhookState | None = None
    # Whether the job's task reached the queue: False from the gateway until it did; None in
    # records from before the field (never taken for phantoms).
    dispatched: bool | None = None
    deleted_at: int | None = None  # photos, outputs and metadata deleted: a tombstone
    batch_id: str | None = None  # the catalog batch the job belongs to
    retry_of: str | None = None  # the job this one retries (its inputs copied)

    @classmethod
    def from_hash(cls, data: Mapping[bytes | str, bytes | str]) -> "JobRecord":
        """The record of a Redis hash written by ``encode_fields``."""
        fields: dict[str, Any] = {}
        for raw_key, raw_value in data.items():
            key, value = as_text(raw_key), as_text(raw_value)
            fields[key] = json.loads(value) if key in JSON_FIELDS else value
        fields["cancel_requested"] = fields.get("cancel_requested") == "1"
        for key in (
            "started_at",
            "finished_at",
            "stage",
            "webhook_url",
            "image_url",
            "back_image_url",
            "dispatched",
            "deleted_at",
            "batch_id",
            "retry_of",
        ):
            if fields.get(key) == "":
                fields[key] = None
        return cls.model_validate(fields)


def encode_fields(record: JobRecord, fields: Iterable[str] | None = None) -> dict[FieldT, EncodableT]:
    """Hash field values of ``record`` (every field, or only ``fields``); None is stored as the
    empty string."""
    out: dict[FieldT, EncodableT] = {}
    for key, value in record.model_dump(mode="json", include=None if fields is None else set(fields)).items():
        if key in JSON_FIELDS:
            out[key] = json.dumps(value, separators=(",", ":"))
        elif isinstance(value, bool):
            out[key] = "1" if value else "0"
        else:
            out[key] = "" if value is None else str(value)
    return out


def _text(value: Any) -> str | None:
    """A metadata value as the text a search compares it with (JSON for non-strings)."""
    if value is None:
        return None
    return value if isinstance(value, str) else json.dumps(value, separators=(",", ":"))


# Turns a record into the values of the fields to change, or None to leave it as it is.
Change = Callable[[JobRecord], dict[str, Any] | None]


@dataclass(frozen=True)
class Page:
    items: list[JobRecord]
    next_cursor: str | None


class JobStore:
    """Create, read, list and advance job records."""

    def __init__(self, client: redis.Redis, prefix: str = "gd:", retention_s: int = 7 * 24 * 3600) -> None:
        self.r = client
        self.prefix = prefix
        self.retention_s = retention_s

    # Keys.
    def job_key(self, job_id: str) -> str:
        return f"{self.prefix}job:{job_id}"

    def status_index(self, status: JobStatus, tenant: str | None = None) -> str:
        """The sorted set of the job ids with ``status`` (of ``tenant``, or of every tenant)."""
        return self._index(tenant, "status", status.value)

    def _index(self, tenant: str | None, kind: str | None = None, value: str | None = None) -> str:
        base = f"{self.prefix}idx:" + (f"t:{tenant}:" if tenant else "")
        return base + ("all" if kind is None else f"{kind}:{value}")

    def _indexes(self, record: JobRecord, kind: str | None = None) -> list[str]:
        """The index keys that list ``record``, or only its ``kind`` ones (``status``)."""
        keys = []
        for tenant in (None, record.tenant):
            if kind in (None, "status"):
                keys.append(self._index(tenant, "status", record.status.value))
            if kind is None:
                keys += [self._index(tenant), self._index(tenant, "garment", record.garment)]
        return keys

    # Records.
    def mark_dispatched(self, job_id: str) -> JobRecord | None:
        """Note that the job's task reached the queue (the reaper takes queued jobs without it
        for phantoms: records whose request failed, written late by a frozen store)."""
        return self.update(job_id, lambda r: None if r.dispatched else {"dispatched": True})

    def new_record(self, tenant: str, garment: str, **fields: Any) -> JobRecord:
        """A queued record with a fresh id (not yet stored)."""
        job_id = new_id()
        t = id_time_ms(job_id)
        return JobRecord(id=job_id, tenant=tenant, garment=garment, created_at=t, updated_at=t, **fields)

    def create(self, record: JobRecord) -> JobRecord:
        """Store a new record and list it."""
        ttl_ms = record.created_at + self.retention_s * 1000 - now_ms()
        if ttl_ms <= 0:
            raise ValueError(f"job {record.id} is older than the retention period")
        key = self.job_key(record.id)
        with self.r.pipeline(transaction=True) as pipe:
            pipe.hset(key, mapping=encode_fields(record))
            pipe.pexpire(key, ttl_ms)
            for index in self._indexes(record):
                pipe.zadd(index, {record.id: 0})
            pipe.execute()
        return record

    def get(self, job_id: str) -> JobRecord | None:
        """The job's record; None when it does not exist (or expired)."""
        data = self.r.hgetall(self.job_key(job_id))
        return JobRecord.from_hash(data) if data else None

    def get_many(self, job_ids: list[str]) -> list[JobRecord | None]:
        """The records of ``job_ids`` in one round trip (None where a job does not exist)."""
        with self.r.pipeline(transaction=False) as pipe:
            for job_id in job_ids:
                pipe.hgetall(self.job_key(job_id))
            replies = pipe.execute()
        return [JobRecord.from_hash(data) if data else None for data in replies]

    def update(self, job_id: str, change: Change) -> JobRecord | None:
        """Apply ``change(record)`` (new field values, validated as the record's, or None for no
        change) atomically; returns the record after it, or None when the job does not exist."""
        key = self.job_key(job_id)
        with self.r.pipeline(transaction=True) as pipe:
            while True:
                try:
                    pipe.watch(key)
                    data = pipe.hgetall(key)
                    if not data:
                        return None
                    record = JobRecord.from_hash(data)
                    changes = change(record)
                    if not changes:
                        pipe.unwatch()
                        return record
                    unknown = changes.keys() - JobRecord.model_fields.keys()
                    if unknown:
                        raise ValueError(f"a job record has no field {', '.join(sorted(unknown))}")
                    changes = {**changes, "updated_at": now_ms()}
                    updated = JobRecord.model_validate(record.model_dump() | changes)
                    pipe.multi()
                    pipe.hset(key, mapping=encode_fields(updated, changes))
                    if updated.status != record.status:
                        old_indexes, new_indexes = self._indexes(record, "status"), self._indexes(updated, "status")
                        for old, new in zip(old_indexes, new_indexes, strict=True):
                            pipe.zrem(old, job_id)
                            pipe.zadd(new, {job_id: 0})
                    pipe.execute()
                    return updated
                except redis.WatchError:
                    continue

    # State changes used by the gateway and the workers.
    def start_attempt(self, job_id: str, max_attempts: int) -> JobRecord | None:
        """Count a worker's start of the job and mark it running. A job that already used
        ``max_attempts`` (each lost with its worker) fails instead. Returns the record after
        the change; its status says whether to run (``running``) or not."""

        def change(record: JobRecord) -> dict[str, Any] | None:
            if record.status.terminal:
                return None
            if record.cancel_requested:
                return {"status": JobStatus.canceled, "finished_at": now_ms(), "stage": None}
            attempts = record.attempts + 1
            if attempts > max_attempts:
                detail = (
                    f"the job was started {record.attempts} times and each time its worker died "
                    "(killed, out of memory or past the hard time limit); giving up"
                )
                return {
                    "status": JobStatus.failed,
                    "finished_at": now_ms(),
                    "stage": None,
                    "error": JobError(code="worker-lost", detail=detail),
                }
            return {
                "status": JobStatus.running,
                "attempts": attempts,
                "started_at": record.started_at or now_ms(),
                "stage": "queued",
                "progress": 0.0,
            }

        return self.update(job_id, change)

    def set_stage(self, job_id: str, stage: str, progress: float) -> JobRecord | None:
        """Record the stage of a running job; returns the record (with ``cancel_requested``)."""
        return self.update(
            job_id, lambda r: {"stage": stage, "progress": progress} if r.status == JobStatus.running else None
        )

    def finish(
        self,
        job_id: str,
        status: JobStatus,
        *,
        error: JobError | None = None,
        result: JobResult | None = None,
        artifacts: list[ArtifactEntry] | None = None,
    ) -> JobRecord | None:
        """End a job unless it has already ended; ``error``, ``result`` and ``artifacts`` are
        set when given."""
        if not status.terminal:
            raise ValueError(f"{status.value} is not a final status")
        given = {"error": error, "result": result, "artifacts": artifacts}
        fields = {name: value for name, value in given.items() if value is not None}

        def change(record: JobRecord) -> dict[str, Any] | None:
            if record.status.terminal:
                return None
            progress = 1.0 if status == JobStatus.succeeded else record.progress
            return {"status": status, "finished_at": now_ms(), "stage": None, "progress": progress, **fields}

        return self.update(job_id, change)

    def request_cancel(self, job_id: str) -> JobRecord | None:
        """Cancel a queued job now; ask a running one to stop at its next stage."""

        def change(record: JobRecord) -> dict[str, Any] | None:
            if record.status == JobStatus.queued:
                return {"status": JobStatus.canceled, "finished_at": now_ms(), "cancel_requested": True}
            if record.status == JobStatus.running and not record.cancel_requested:
                return {"cancel_requested": True}
            return None

        return self.update(job_id, change)

    def tombstone(self, job_id: str) -> JobRecord | None:
        """Forget what a job held (artifacts, metadata, result, webhook URL) once it has ended;
        a queued job is canceled first. Returns the record after it (a running job unchanged)."""

        def change(record: JobRecord) -> dict[str, Any] | None:
            if record.status == JobStatus.running or record.deleted_at is not None:
                return None
            ended = {} if record.status.terminal else {"status": JobStatus.canceled, "finished_at": now_ms()}
            return ended | {
                "artifacts": [],
                "metadata": {},
                "result": None,
                "webhook_url": None,
                "image_url": None,
                "back_image_url": None,
                "deleted_at": now_ms(),
            }

        return self.update(job_id, change)

    def count_by_status(self) -> dict[JobStatus, int]:
        """How many jobs of every tenant have each status (within the retention period)."""
        cutoff = "(" + lowest_id(now_ms() - self.retention_s * 1000)
        with self.r.pipeline(transaction=False) as pipe:
            for status in JobStatus:
                index = self._index(None, "status", status.value)
                pipe.zremrangebylex(index, "-", cutoff)
                pipe.zcard(index)
            replies = pipe.execute()
        return dict(zip(JobStatus, replies[1::2], strict=True))

    # Listing.
    def list(
        self,
        tenant: str | None,
        status: JobStatus | None = None,
        garment: str | None = None,
        created_after_ms: int | None = None,
        created_before_ms: int | None = None,
        cursor: str | None = None,
        limit: int = 20,
        metadata: dict[str, str] | None = None,
        batch_id: str | None = None,
    ) -> Page:
        """Jobs newest first. ``tenant`` None lists every tenant's. ``metadata``: fields that
        must equal these values (compared as text: ``{"sku": "TS-1"}``). ``cursor`` is the last id
        of the previous page. ``next_cursor`` is None on the last page. A page may hold
        fewer than ``limit`` jobs (and still have a cursor) when the filters skipped more
        than ``SCAN_BUDGET`` entries."""
        if status is not None:
            index = self._index(tenant, "status", status.value)
        elif garment is not None:
            index = self._index(tenant, "garment", garment)
        else:
            index = self._index(tenant)
        cutoff = lowest_id(now_ms() - self.retention_s * 1000)
        self.r.zremrangebylex(index, "-", "(" + cutoff)
        upper = cursor
        if created_before_ms is not None:
            bound = lowest_id(created_before_ms)
            upper = bound if upper is None else min(upper, bound)
        lower = max(cutoff, lowest_id(created_after_ms)) if created_after_ms is not None else cutoff
        items: list[JobRecord] = []
        scanned = 0
        for job_id, record in self._scan(index, upper, lower):
            scanned += 1
            if (
                record is not None
                and (garment is None or record.garment == garment)
                and (status is None or record.status == status)
                and (batch_id is None or record.batch_id == batch_id)
                and all(_text(record.metadata.get(k)) == v for k, v in (metadata or {}).items())
            ):
                if len(items) == limit:  # one more exists: the page is not the last
                    return Page(items, items[-1].id)
                items.append(record)
            if scanned >= SCAN_BUDGET:  # everything up to job_id has been looked at
                return Page(items, job_id)
        return Page(items, None)

    def _scan(
        self, index: str, upper: str | None, lower: str, batch: int = 100
    ) -> Iterator[tuple[str, JobRecord | None]]:
        """Ids of ``index`` below ``upper`` (exclusive) down to ``lower``, with their records
        (None where a record has expired; its index entry is dropped)."""
        while True:
            ids = [
                as_text(m)
                for m in self.r.zrevrangebylex(
                    index, "+" if upper is None else "(" + upper, "[" + lower, start=0, num=batch
                )
            ]
            if not ids:
                return
            with self.r.pipeline(transaction=False) as pipe:
                for job_id in ids:
                    pipe.hgetall(self.job_key(job_id))
                rows = pipe.execute()
            for job_id, data in zip(ids, rows, strict=True):
                if not data:
                    self.r.zrem(index, job_id)
                yield job_id, JobRecord.from_hash(data) if data else None
            if len(ids) < batch:
                return
            upper = ids[-1]
