"""Jobs left ``running`` by a worker that is gone (its main process killed, its machine lost).

A running job is orphaned when no live worker heartbeat (``services.store.workers``) lists it
and its record has not changed for ``grace_ms`` (a job that has just started may not be in a
heartbeat yet). Celery would deliver its message again only after the visibility timeout (an
hour); the reaper, run by beat every ``REAP_INTERVAL_S``, ends the wait within a minute: a job
whose cancel was asked is canceled, one that has attempts left is queued again (the caller sends
its task), and the rest fail with ``worker-lost``.
"""

from dataclasses import dataclass
from typing import Any

from api_schemas.jobs import JobError, JobStatus
from services.store.jobs import JobRecord, JobStore, now_ms
from services.store.workers import HEARTBEAT_TTL_S, WorkerRegistry

REAP_INTERVAL_S = 20.0
GRACE_MS = 2 * HEARTBEAT_TTL_S * 1000


@dataclass(frozen=True)
class Reaped:
    job_id: str
    status: JobStatus  # after the reaper: queued (to be sent again), canceled or failed


def reap(jobs: JobStore, registry: WorkerRegistry, max_attempts: int, grace_ms: int = GRACE_MS) -> list[Reaped]:
    """End or requeue every orphaned running job; returns what became of each."""
    live = {t.job_id for w in registry.alive() for t in w.active if t.job_id}
    running = jobs.r.zrange(jobs.status_index(JobStatus.running), 0, -1)
    out = []
    for member in running:
        job_id = member.decode() if isinstance(member, bytes) else str(member)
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
