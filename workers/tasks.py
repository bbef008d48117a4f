"""Celery tasks (by name: the gateway queues ``digitize.run`` without importing this) and
the worker's process signals."""

import logging
import time
from functools import lru_cache

import redis
from celery import Task
from celery.exceptions import TimeLimitExceeded
from celery.signals import task_postrun, task_prerun, worker_process_init

from api_schemas.jobs import JobError, JobStatus
from services.logs import current_job
from services.settings import get_settings
from services.store.artifact_store import artifact_store
from services.store.connection import redis_client
from services.store.jobs import JobStore
from services.store.metrics import MetricsStore
from services.store.reaper import reap, reap_phantoms
from services.store.workers import WorkerRegistry
from services.webhooks.delivery import Webhooks
from workers import models
from workers.celery_app import app
from workers.digitize import JobRunner
from workers.queues import (
    DIGITIZE_QUEUE,
    DIGITIZE_TASK,
    PURGE_TASK,
    REAP_TASK,
    WEBHOOK_QUEUE,
    WEBHOOK_SCAN_TASK,
    WEBHOOK_TASK,
    priority,
)

log = logging.getLogger(__name__)


@lru_cache(maxsize=1)
def runner() -> JobRunner:
    """This process's stores (created after the fork, so no connection is shared)."""
    settings = get_settings()
    client = redis_client(settings, patient=True)
    return JobRunner(
        settings,
        JobStore(client, settings.key_prefix, settings.job_retention_s),
        artifact_store(settings),
        MetricsStore(client, settings.key_prefix),
    )


@lru_cache(maxsize=1)
def webhooks() -> Webhooks:
    """This process's webhook deliveries, on the job store's client."""
    settings = get_settings()
    jobs = runner().jobs
    return Webhooks(settings, jobs.r, jobs)


def notify(job_id: str) -> None:
    """Queue the webhook of a job that has just ended, if it has one, and its batch's
    ``batch.completed`` if it was the batch's last."""
    if webhooks().schedule(job_id):
        app.send_task(WEBHOOK_TASK, args=[job_id], queue=WEBHOOK_QUEUE)
    record = runner().jobs.get(job_id)
    if record is not None and record.batch_id and (subject := webhooks().batch_progressed(record.batch_id)):
        app.send_task(WEBHOOK_TASK, args=[subject], queue=WEBHOOK_QUEUE)


@worker_process_init.connect
def _load_models(**_: object) -> None:
    models.preload(get_settings())


@task_prerun.connect
def _job_context(args: tuple | None = None, **_: object) -> None:
    """Tag the task's log records with its job (every task but the scans takes a job id)."""
    current_job.set(args[0] if args else None)


@task_postrun.connect
def _end_job_context(**_: object) -> None:
    current_job.set(None)


class DigitizeTask(Task):
    def on_failure(self, exc: Exception, task_id: str, args: tuple, kwargs: dict, einfo: object) -> None:
        """Celery calls this in the worker's main process when a task passes its hard time
        limit (the task's own errors never get here: ``JobRunner`` records them)."""
        if isinstance(exc, TimeLimitExceeded) and args:
            limit = get_settings().task_time_limit_s
            error = JobError(code="timeout", detail=f"the job was stopped after {limit} s")
            runner().jobs.finish(args[0], JobStatus.failed, error=error)
            notify(args[0])


# A job store that cannot be reached is retried (the job record counts the attempts).
STORE_DOWN = {
    "autoretry_for": (redis.ConnectionError, redis.TimeoutError),
    "retry_backoff": 2,
    "retry_backoff_max": 60,
    "max_retries": 20,
}


@app.task(name=DIGITIZE_TASK, base=DigitizeTask, **STORE_DOWN)
def digitize(job_id: str) -> None:
    """Run the job (``JobRunner``), then queue its webhook if it succeeded or failed."""
    status = runner().run(job_id)
    if status is not None and status.terminal:
        notify(job_id)


@app.task(name=WEBHOOK_TASK, **STORE_DOWN)
def deliver_webhook(subject: str) -> None:
    """One delivery attempt of a job's event (its id) or a batch's (``batch:<id>``)."""
    webhooks().deliver(subject)


@app.task(name=WEBHOOK_SCAN_TASK)
def scan_webhooks() -> None:
    """Queue the deliveries whose retry is due (run by Celery beat)."""
    for subject in webhooks().claim_due():
        app.send_task(WEBHOOK_TASK, args=[subject], queue=WEBHOOK_QUEUE)


@app.task(name=PURGE_TASK)
def purge() -> int:
    """Delete the artifacts of jobs past the retention period (their records expire by TTL)."""
    settings = get_settings()
    removed = runner().artifacts.purge_before(int(time.time() * 1000) - settings.job_retention_s * 1000)
    log.info("purged the artifacts of %d jobs", removed)
    return removed


@app.task(name=REAP_TASK)
def reap_orphans() -> int:
    """Requeue or end the running jobs whose worker is gone (``services.store.reaper``)."""
    settings = get_settings()
    jobs = runner().jobs
    reaped = reap(jobs, WorkerRegistry(jobs.r, settings.key_prefix), settings.max_attempts)
    for job in reaped:
        log.warning("job %s had no live worker: %s", job.job_id, job.status.value)
        if job.status == JobStatus.queued:
            record = jobs.get(job.job_id)
            app.send_task(
                DIGITIZE_TASK,
                args=[job.job_id],
                queue=DIGITIZE_QUEUE,
                priority=priority(record.batch_id if record else None),
            )
        else:
            notify(job.job_id)
    with app.connection_for_write() as connection:
        broker = connection.default_channel.client  # the broker's own Redis client
        phantoms = reap_phantoms(jobs, broker, DIGITIZE_QUEUE)
    for job in phantoms:
        log.warning("job %s never reached the queue: failed", job.job_id)
        runner().artifacts.delete_job(job.job_id)
        notify(job.job_id)
    return len(reaped) + len(phantoms)
