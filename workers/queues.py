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
# served first): interactive jobs go at 0, batch jobs behind them.
PRIORITY_SEPARATOR = "\x06\x16"
PRIORITY_STEPS = (0, 3, 6, 9)
INTERACTIVE_PRIORITY = 0
BATCH_PRIORITY = 6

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


def priority(batch_id: str | None) -> int:
    """The priority a job's task is queued at: batch jobs wait behind single jobs."""
    return BATCH_PRIORITY if batch_id else INTERACTIVE_PRIORITY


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
