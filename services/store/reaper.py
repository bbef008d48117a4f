"""Jobs left ``running`` by a worker that is gone (its main process killed, its machine lost).

A running job is orphaned when no live worker heartbeat (``services.store.workers``) lists it
and its record has not changed for ``grace_ms`` (a job that has just started may not be in a
heartbeat yet). Celery would deliver its message again only after the visibility timeout (an
hour); the reaper, run by beat every ``REAP_INTERVAL_S``, ends the wait within a minute: a job
whose cancel was asked is canceled, one that has attempts left is queued again (the caller sends
its task), and the rest fail with ``worker-lost``.

It also ends **phantoms**: queued records whose task never reached the queue (``dispatched``
False past ``GRACE_MS``, and no message of the queue names them), written late by a store that
froze while the gateway answered 503. They fail with ``queue-unavailable``, as the client was
told, and their photos are the caller's to delete.
"""

from dataclasses import dataclass
from typing import Any

import redis

from api_schemas.jobs import JobError, JobStatus
from services.store.connection import as_text
from services.store.ids import lowest_id
from services.store.jobs import JobRecord, JobStore, now_ms
from services.store.workers import HEARTBEAT_TTL_S, WorkerRegistry
from workers.queues import queue_lists

REAP_INTERVAL_S = 20.0
GRACE_MS = 2 * HEARTBEAT_TTL_S * 1000


@dataclass(frozen=True)
class Reaped:
    job_id: str
    status: JobStatus  # after the reaper: queued (to be sent again), canceled or failed


def reap_phantoms(
    jobs: JobStore, broker: redis.Redis, queue: str, grace_ms: int = GRACE_MS, limit: int = 100
) -> list[Reaped]:
    """Fail the queued jobs whose task never reached ``queue`` (see the module's docstring)."""
    out = []
    cutoff = lowest_id(now_ms() - grace_ms)  # ids sort by creation time
    members = jobs.r.zrangebylex(jobs.status_index(JobStatus.queued), "-", f"({cutoff}", start=0, num=limit)
    messages: list[bytes] | None = None
    for job_id in (as_text(m) for m in members if isinstance(m, bytes)):
        record = jobs.get(job_id)
        if record is None or record.status != JobStatus.queued or record.dispatched is not False:
            continue
        if messages is None:  # read once, and only when there is a candidate
            messages = [m for name in queue_lists(queue) for m in broker.lrange(name, 0, -1) if isinstance(m, bytes)]
        if any(job_id.encode() in m for m in messages):
            jobs.mark_dispatched(job_id)
            continue
        error = JobError(code="queue-unavailable", detail="the job could not be queued (its request failed)")
        if jobs.finish(job_id, JobStatus.failed, error=error) is not None:
            out.append(Reaped(job_id, JobStatus.failed))
    return out


def reap(jobs: JobStore, registry: WorkerRegistry, max_attempts: int, grace_ms: int = GRACE_MS) -> list[Reaped]:
    """End or requeue every orphaned running job; returns what became of each."""
    live = {t.job_id for w in registry.alive() for t in w.active if t.job_id}
    running = [as_text(m) for m in jobs.r.zrange(jobs.status_index(JobStatus.running), 0, -1) if isinstance(m, bytes)]
    out = []
    for job_id in running:
        if job_id in live:
            continue
        out += _reap_one(jobs, job_id, max_attempts, grace_ms)
    return out


def _reap_one(jobs: JobStore, job_id: str, max_attempts: int, grace_ms: int) -> list[Reaped]:
    """``[Reaped]`` when this call changed the job (the last of its optimistic tries decides)."""
    changed: list[JobStatus] = []

    def change(record: JobRecord) -> dict[str, Any] | None:
        update = _orphan_change(record, max_attempts, grace_ms)
        changed[:] = [update["status"]] if update else []
        return update

    jobs.update(job_id, change)
    return [Reaped(job_id, status) for status in changed]


def _orphan_change(record: JobRecord, max_attempts: int, grace_ms: int) -> dict[str, Any] | None:
    if record.status != JobStatus.running or now_ms() - record.updated_at < grace_ms:
        return None
    if record.cancel_requested:
        return {"status": JobStatus.canceled, "finished_at": now_ms(), "stage": None}
    if record.attempts >= max_attempts:
        detail = f"the job's worker was lost {record.attempts} times (no heartbeat lists it); giving up"
        return {
            "status": JobStatus.failed,
            "finished_at": now_ms(),
            "stage": None,
            "error": JobError(code="worker-lost", detail=detail),
        }
    return {"status": JobStatus.queued, "stage": None, "progress": 0.0}
