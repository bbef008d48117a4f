"""Worker heartbeats in Redis: each Celery worker writes what it is and what it runs every
few seconds, so that any gateway can list the live workers without asking Celery (a
remote-control broadcast would wait for answers and need the workers' event machinery).

Layout (under the key prefix):

- ``workers``: a sorted set of worker names scored by the time of their last heartbeat (ms);
- ``worker:<name>``: the worker's last heartbeat (JSON, ``WorkerStatus``), expiring after
  ``ttl_s``, so that a worker killed without a goodbye drops out by itself.
"""

import redis

from api_schemas.admin import WorkerStatus
from services.store.connection import as_text
from services.store.jobs import now_ms

HEARTBEAT_INTERVAL_S = 5.0
HEARTBEAT_TTL_S = 15  # three missed heartbeats


class WorkerRegistry:
    def __init__(self, client: redis.Redis, prefix: str = "gd:", ttl_s: int = HEARTBEAT_TTL_S) -> None:
        self.r = client
        self.ttl_s = ttl_s
        self.index = f"{prefix}workers"
        self.prefix = f"{prefix}worker:"

    def beat(self, status: WorkerStatus) -> None:
        """Record a heartbeat."""
        with self.r.pipeline(transaction=True) as pipe:
            pipe.set(self.prefix + status.name, status.model_dump_json(), ex=self.ttl_s)
            pipe.zadd(self.index, {status.name: int(status.seen_at.timestamp() * 1000)})
            pipe.execute()

    def remove(self, name: str) -> None:
        """Forget a worker that shuts down."""
        with self.r.pipeline(transaction=True) as pipe:
            pipe.delete(self.prefix + name)
            pipe.zrem(self.index, name)
            pipe.execute()

    def alive(self) -> list[WorkerStatus]:
        """The workers heard from within the TTL, by name; older entries are dropped."""
        self.r.zremrangebyscore(self.index, "-inf", f"({now_ms() - self.ttl_s * 1000}")
        # Members only (no scores asked for): bytes, as our clients do not decode replies.
        names = sorted(as_text(m) for m in self.r.zrange(self.index, 0, -1) if isinstance(m, bytes | str))
        if not names:
            return []
        beats = self.r.mget([self.prefix + name for name in names])
        return [WorkerStatus.model_validate_json(beat) for beat in beats if beat is not None]
