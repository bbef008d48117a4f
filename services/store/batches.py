"""Batches in Redis: ``<prefix>batch:<id>`` holds the tenant, the creation time and the items
(``[{sku, job_id, error}]`` as JSON, in manifest order), expiring with the jobs' retention;
``<prefix>idx:t:<tenant>:batches`` lists a tenant's batches (score 0, ids sort by time). A
batch's progress is read from its jobs' records each time (one pipelined read of their status),
so it can never disagree with them."""

import json
from dataclasses import dataclass
from typing import Any

import redis

from api_schemas.jobs import JobStatus
from services.store.connection import as_text
from services.store.ids import id_time_ms, new_id
from services.store.jobs import JobStore


@dataclass(frozen=True)
class Batch:
    id: str
    tenant: str
    items: list[dict[str, Any]]  # {sku, job_id | None, error | None}

    @property
    def created_at_ms(self) -> int:
        return id_time_ms(self.id)


class BatchStore:
    def __init__(self, client: redis.Redis, jobs: JobStore, prefix: str, retention_s: int) -> None:
        self.r, self.jobs, self.prefix, self.retention_s = client, jobs, prefix, retention_s

    def _key(self, batch_id: str) -> str:
        return f"{self.prefix}batch:{batch_id}"

    def _index(self, tenant: str) -> str:
        return f"{self.prefix}idx:t:{tenant}:batches"

    def create(self, tenant: str, items: list[dict[str, Any]]) -> Batch:
        batch = Batch(new_id(), tenant, items)
        with self.r.pipeline(transaction=True) as pipe:
            pipe.hset(self._key(batch.id), mapping={"tenant": tenant, "items": json.dumps(items)})
            pipe.expire(self._key(batch.id), self.retention_s)
            pipe.zadd(self._index(tenant), {batch.id: 0})
            pipe.execute()
        return batch

    def get(self, batch_id: str) -> Batch | None:
        data = self.r.hgetall(self._key(batch_id))
        if not data:
            return None
        fields = {as_text(k): as_text(v) for k, v in data.items()}
        return Batch(batch_id, fields["tenant"], json.loads(fields["items"]))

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

    def list(self, tenant: str, cursor: str | None, limit: int) -> tuple[list[Batch], str | None]:
        """The tenant's batches, newest first, and the next page's cursor."""
        high = f"({cursor}" if cursor else "+"
        ids = [as_text(m) for m in self.r.zrevrangebylex(self._index(tenant), high, "-", start=0, num=limit + 1)]
        batches = [b for b in (self.get(i) for i in ids[:limit]) if b is not None]
        return batches, ids[limit - 1] if len(ids) > limit else None
