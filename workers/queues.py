"""The names that cross from the gateway to the workers: queues, tasks, and the Celery settings
that a producer and the workers must agree on.

No Celery app here, nor Celery itself: the gateway imports this module to send tasks by name
(``services.gateway.queue``) and loads nothing of the workers; ``workers.celery_app`` builds
the workers' app from the same settings.
"""

from typing import Any

from services.settings import Settings

DIGITIZE_QUEUE = "digitize"
WEBHOOK_QUEUE = "webhooks"
QUEUES = (DIGITIZE_QUEUE, WEBHOOK_QUEUE)

# Kombu's Redis transport keeps a queue as one list per priority step (0, the bare name, is
# served first). A tenant's first FAIR_SHARE waiting single jobs go at 0 and the rest at 3, so
# one tenant's backlog never holds back another tenant's first jobs; batch jobs go behind every
# single job, at 6 for a tenant's first FAIR_SHARE waiting jobs and 9 past them.
PRIORITY_SEPARATOR = "\x06\x16"
PRIORITY_STEPS = (0, 3, 6, 9)
INTERACTIVE_PRIORITY = 0
BUSY_PRIORITY = 3
BATCH_PRIORITY = 6
BUSY_BATCH_PRIORITY = 9
FAIR_SHARE = 4

DIGITIZE_TASK = "digitize.run"
WEBHOOK_TASK = "webhooks.deliver"
WEBHOOK_SCAN_TASK = "webhooks.scan"
PURGE_TASK = "maintenance.purge"
REAP_TASK = "maintenance.reap"

# Maintenance runs beside the webhooks: light, and never behind a queue of digitizations.
TASK_ROUTES = {
    DIGITIZE_TASK: {"queue": DIGITIZE_QUEUE},
    "webhooks.*": {"queue": WEBHOOK_QUEUE},
    "maintenance.*": {"queue": WEBHOOK_QUEUE},
}


def queue_lists(queue: str) -> list[str]:
    """The broker's Redis lists that hold ``queue``'s waiting messages, highest priority first."""
    return [queue if step == 0 else f"{queue}{PRIORITY_SEPARATOR}{step}" for step in PRIORITY_STEPS]


def priority(batch_id: str | None, waiting: int = 0) -> int:
    """The priority a job's task is queued at, given how many of its tenant's jobs wait before
    it: batch jobs behind single jobs, and within each a tenant's backlog behind the others'
    first jobs."""
    busy = waiting >= FAIR_SHARE
    if batch_id:
        return BUSY_BATCH_PRIORITY if busy else BATCH_PRIORITY
    return BUSY_PRIORITY if busy else INTERACTIVE_PRIORITY


def broker_config(settings: Settings) -> dict[str, Any]:
    """Celery settings shared by every app on the broker: where it is, how messages are encoded
    and routed, and the transport options (a producer and its consumers must use the same)."""
    return {
        "broker_url": settings.broker,
        "task_serializer": "json",
        "accept_content": ["json"],
        # Results live in our job records; Celery keeps none.
        "task_ignore_result": True,
        "result_backend": None,
        "broker_transport_options": {"visibility_timeout": settings.visibility_timeout_s},
        "task_default_queue": DIGITIZE_QUEUE,
        "task_routes": TASK_ROUTES,
    }
