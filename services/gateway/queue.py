"""Queues digitization tasks by name: the gateway never imports the task code."""

from kombu.exceptions import OperationalError

from services.settings import DIGITIZE_QUEUE, DIGITIZE_TASK, Settings
from workers.celery_app import make_celery


class QueueUnavailable(RuntimeError):
    pass


class JobQueue:
    def __init__(self, settings: Settings) -> None:
        self.celery = make_celery(settings)

    def enqueue(self, job_id: str) -> None:
        """Queue the digitization of ``job_id``; raises ``QueueUnavailable``."""
        try:
            self.celery.send_task(
                DIGITIZE_TASK,
                args=[job_id],
                queue=DIGITIZE_QUEUE,
                retry=True,
                retry_policy={"max_retries": 2, "interval_start": 0.2},
            )
        except OperationalError as exc:
            raise QueueUnavailable(str(exc)) from exc
