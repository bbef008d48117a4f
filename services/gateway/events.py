"""Events of jobs that end in the gateway (canceled while queued, deleted) rather than in a
worker: the job's own event and, when it was its batch's last, ``batch.completed``."""

import logging

from services.gateway.queue import JobQueue, QueueUnavailable
from services.store.jobs import JobRecord
from services.webhooks.delivery import Webhooks

log = logging.getLogger(__name__)


def job_ended(webhooks: Webhooks, queue: JobQueue, record: JobRecord) -> None:
    """Plan and queue the events of ``record``, a job that has just ended here."""
    subjects = [record.id] if webhooks.schedule(record.id) else []
    if record.batch_id and (subject := webhooks.batch_progressed(record.batch_id)):
        subjects.append(subject)
    for subject in subjects:
        try:
            queue.enqueue_webhook(subject)
        except QueueUnavailable as exc:  # planned: the scheduler queues it once its lease ends
            log.warning("the event of %s waits for the scheduler: %s", subject, exc)


def batch_progressed(webhooks: Webhooks, queue: JobQueue, batch_id: str) -> None:
    """Queue ``batch.completed`` if the batch has just completed (all its items rejected)."""
    if subject := webhooks.batch_progressed(batch_id):
        try:
            queue.enqueue_webhook(subject)
        except QueueUnavailable as exc:
            log.warning("the event of %s waits for the scheduler: %s", subject, exc)
