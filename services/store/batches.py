"""Batches in Redis: ``<prefix>batch:<id>`` holds the tenant, the items (``[{sku, job_id,
error}]`` as JSON, in manifest order), the batch's webhook URL, when it completed and the
delivery of its ``batch.completed`` event, expiring with the jobs' retention;
``<prefix>idx:t:<tenant>:batches`` lists a tenant's batches and ``<prefix>idx:batches`` every
tenant's (score 0, ids sort by time; ids of expired batches are skipped when read). A
batch's progress is read from its jobs' records each time (one pipelined read of their status),
so it can never disagree with them; it completes once, when the last of its jobs ends."""

import json
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import redis
from redis.typing import EncodableT, FieldT

from api_schemas.batches import BatchItem, BatchPublic
from api_schemas.jobs import JobStatus
from services.store.connection import as_text
from services.store.ids import id_time_ms, new_id
from services.store.jobs import JobStore, WebhookState, now_ms
from services.store.public import webhook_status


@dataclass(frozen=True)
class Batch:
    id: str
    tenant: str
    items: list[dict[str, Any]]  # {sku, job_id | None, error | None}
    webhook_url: str | None = None
    completed_at_ms: int | None = None
    webhook: WebhookState | None = None

    @property
    def created_at_ms(self) -> int:
        return id_time_ms(self.id)


def _time(ms: int | None) -> datetime | None:
    return None if ms is None else datetime.fromtimestamp(ms / 1000, tz=UTC)


class BatchStore:
    def __init__(self, client: redis.Redis, jobs: JobStore, prefix: str, retention_s: int) -> None:
        self.r, self.jobs, self.prefix, self.retention_s = client, jobs, prefix, retention_s

    def _key(self, batch_id: str) -> str:
        return f"{self.prefix}batch:{batch_id}"

    def _index(self, tenant: str | None) -> str:
        return f"{self.prefix}idx:batches" if tenant is None else f"{self.prefix}idx:t:{tenant}:batches"

    @staticmethod
    def new_id() -> str:
        return new_id()

    def create(
        self, tenant: str, items: list[dict[str, Any]], webhook_url: str | None = None, batch_id: str | None = None
    ) -> Batch:
        """Store a batch (``batch_id`` from ``new_id``, when its jobs must name it first)."""
        batch = Batch(batch_id or new_id(), tenant, items, webhook_url)
        fields: dict[FieldT, EncodableT] = {
            "tenant": tenant,
            "items": json.dumps(items),
            "webhook_url": webhook_url or "",
        }
        with self.r.pipeline(transaction=True) as pipe:
            pipe.hset(self._key(batch.id), mapping=fields)
            pipe.expire(self._key(batch.id), self.retention_s)
            pipe.zadd(self._index(tenant), {batch.id: 0})
            pipe.zadd(self._index(None), {batch.id: 0})
            pipe.execute()
        return batch

    def get(self, batch_id: str) -> Batch | None:
        data = self.r.hgetall(self._key(batch_id))
        if not data:
            return None
        fields = {as_text(k): as_text(v) for k, v in data.items()}
        return Batch(
            batch_id,
            fields["tenant"],
            json.loads(fields["items"]),
            fields.get("webhook_url") or None,
            int(fields["completed_at"]) if fields.get("completed_at") else None,
            WebhookState.model_validate_json(fields["webhook"]) if fields.get("webhook") else None,
        )

    def statuses(self, batch: Batch) -> list[JobStatus | None]:
        """Each item's job status now (None: no job, or it expired)."""
        with self.r.pipeline(transaction=False) as pipe:
            for item in batch.items:
                if item.get("job_id"):
                    pipe.hget(self.jobs.job_key(item["job_id"]), "status")
            replies = iter(pipe.execute())
        return [
            (JobStatus(as_text(s)) if (s := next(replies)) is not None else None) if item.get("job_id") else None
            for item in batch.items
        ]

    def ended(self, batch: Batch) -> int:
        """How many items have ended: their job ended (or expired), or they were rejected."""
        return sum(status is None or status.terminal for status in self.statuses(batch))

    def complete(self, batch_id: str) -> Batch | None:
        """Mark the batch completed if every item has ended; the batch when this call did it
        (once per batch, however many callers see its last job end)."""
        batch = self.get(batch_id)
        if batch is None or batch.completed_at_ms is not None or self.ended(batch) < len(batch.items):
            return None
        at = now_ms()
        if not self.r.hsetnx(self._key(batch_id), "completed_at", at):
            return None
        return Batch(batch.id, batch.tenant, batch.items, batch.webhook_url, at, batch.webhook)

    def update_webhook(self, batch_id: str, change: Callable[[Batch], WebhookState | None]) -> WebhookState | None:
        """Apply ``change(batch)`` (its new delivery state, or None for no change) atomically;
        returns the state after it (None when the batch is gone)."""
        key = self._key(batch_id)
        with self.r.pipeline(transaction=True) as pipe:
            while True:
                try:
                    pipe.watch(key)
                    batch = self.get(batch_id)
                    if batch is None:
                        return None
                    state = change(batch)
                    if state is None:
                        pipe.unwatch()
                        return batch.webhook
                    pipe.multi()
                    pipe.hset(key, "webhook", state.model_dump_json())
                    pipe.execute()
                    return state
                except redis.WatchError:
                    continue

    def list(self, tenant: str | None, cursor: str | None, limit: int) -> tuple[list[Batch], str | None]:
        """The tenant's batches (every tenant's for None), newest first, and the next page's cursor."""
        high = f"({cursor}" if cursor else "+"
        ids = [as_text(m) for m in self.r.zrevrangebylex(self._index(tenant), high, "-", start=0, num=limit + 1)]
        batches = [b for b in (self.get(i) for i in ids[:limit]) if b is not None]
        return batches, ids[limit - 1] if len(ids) > limit else None

    def public(self, batch: Batch, cursor: str | None = None, limit: int = 100) -> BatchPublic:
        """The API's view: counts, progress and one page of items (``cursor``: the index to
        start at; ``limit`` 0 leaves the items out, as webhook payloads do)."""
        statuses = self.statuses(batch)
        pairs = list(zip(batch.items, statuses, strict=True))
        counts: dict[str, int] = {}
        for item, status in pairs:
            key = status.value if status is not None else ("rejected" if item.get("error") else "expired")
            counts[key] = counts.get(key, 0) + 1
        ended = sum(status is None or status.terminal for status in statuses)
        start = int(cursor) if cursor and cursor.isdigit() else 0
        page = [
            BatchItem(sku=item["sku"], job_id=item.get("job_id"), status=status, error=item.get("error"))
            for item, status in pairs[start : start + limit]
        ]
        return BatchPublic(
            id=batch.id,
            tenant=batch.tenant,
            created_at=_time(batch.created_at_ms),
            completed_at=_time(batch.completed_at_ms),
            count=len(batch.items),
            counts=counts,
            progress=ended / len(batch.items) if batch.items else 1.0,
            done=ended == len(batch.items),
            webhook_url=batch.webhook_url,
            webhook=webhook_status(batch.webhook) if batch.webhook else None,
            items=page,
            next_cursor=str(start + limit) if limit and start + limit < len(batch.items) else None,
        )
