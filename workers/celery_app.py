"""The workers' Celery application, built when this module is imported; the names and broker
settings it shares with the gateway's producer are in ``workers.queues``.

Importing this module imports Celery only; the tasks (and so the pipeline) load in workers,
through ``include``. Run a worker with::

    celery -A workers.celery_app worker -Q digitize -c 2
"""

from celery import Celery
from celery.signals import setup_logging

from services.logs import configure_logging
from services.settings import Settings, get_settings
from services.store.reaper import REAP_INTERVAL_S
from workers.queues import PURGE_TASK, REAP_TASK, WEBHOOK_SCAN_TASK, broker_config


def make_celery(settings: Settings) -> Celery:
    """The workers' app: the shared broker settings, the tasks, and how workers run them."""
    app = Celery("garment_digitizer", include=["workers.tasks", "workers.heartbeat"])
    app.conf.update(broker_config(settings))
    app.conf.update(
        # A message is acknowledged after its task ends, and goes back to the queue if the
        # worker process dies under it; the job record counts the attempts.
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        worker_prefetch_multiplier=1,
        task_soft_time_limit=settings.task_soft_time_limit_s,
        task_time_limit=settings.task_time_limit_s,
        # A worker outlives any outage of the broker: it reconnects by itself, however long
        # it takes (Celery's default gives up after 100 tries and the worker exits), and a task
        # running meanwhile goes on (its job store waits for Redis, services/store/connection.py)
        # rather than being canceled; its message, which the lost connection can no longer
        # acknowledge, is delivered again after the visibility timeout and finds the job ended.
        broker_connection_retry_on_startup=True,
        broker_connection_retry=True,
        broker_connection_max_retries=None,
        worker_cancel_long_running_tasks_on_connection_loss=False,
        # Model loading in worker_process_init may take longer than Celery's 4 s default.
        worker_proc_alive_timeout=120,
        worker_send_task_events=False,
        beat_schedule={
            "purge-artifacts": {"task": PURGE_TASK, "schedule": 3600.0},
            "webhook-retries": {"task": WEBHOOK_SCAN_TASK, "schedule": settings.webhook_scan_interval_s},
            "reap-orphaned-jobs": {"task": REAP_TASK, "schedule": REAP_INTERVAL_S},
        },
    )
    return app


@setup_logging.connect
def _logging(loglevel: int | str | None = None, **_: object) -> None:
    """Workers and beat log like the gateway (``GD_LOG_FORMAT``); ``-l`` sets the level."""
    configure_logging(get_settings(), "worker", loglevel)


app = make_celery(get_settings())
