"""Queues digitization tasks by name: the gateway imports neither the task code nor the
workers' app module (``workers.celery_app``, which builds its app at import time), only the
names and broker settings of ``workers.queues``."""

from celery import Celery
from kombu.exceptions import OperationalError

from services.settings import Settings
from workers.queues import (
    DIGITIZE_QUEUE,
    DIGITIZE_TASK,
    INTERACTIVE_PRIORITY,
    WEBHOOK_QUEUE,
    WEBHOOK_TASK,
    broker_config,
)


class QueueUnavailable(RuntimeError):
    pass


class JobQueue:
    """The gateway's producer: a Celery app that knows no tasks and only sends them, in the
    Celery message protocol, to the workers' queues."""

    def __init__(self, settings: Settings) -> None:
        # Not the process's current app: a producer must not become the default of other code.
        self.celery = Celery("garment_digitizer", set_as_current=False)
        self.celery.conf.update(broker_config(settings))

    def enqueue(self, job_id: str, priority: int = INTERACTIVE_PRIORITY) -> None:
        """Queue the digitization of ``job_id`` (``workers.queues.priority``); raises
        ``QueueUnavailable``."""
        try:
            self.celery.send_task(
                DIGITIZE_TASK,
                args=[job_id],
                queue=DIGITIZE_QUEUE,
                priority=priority,
                retry=True,
                retry_policy={"max_retries": 2, "interval_start": 0.2},
            )
        except OperationalError as exc:
            raise QueueUnavailable(str(exc)) from exc

    def enqueue_webhook(self, subject: str) -> None:
        """Queue the first delivery of an event (``Webhooks.deliver``'s subject: a job id or a
        batch's); the scheduler retries it if this fails."""
        try:
            self.celery.send_task(WEBHOOK_TASK, args=[subject], queue=WEBHOOK_QUEUE, retry=False)
        except OperationalError as exc:
            raise QueueUnavailable(str(exc)) from exc
