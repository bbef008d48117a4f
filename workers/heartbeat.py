"""Worker heartbeats (``services.store.workers``): a thread of the worker's main process, which
tracks the tasks its pool runs, writes the worker's name, queues, pool size and running tasks
every few seconds, from ``worker_ready`` until ``worker_shutdown``."""

import logging
import os
import threading
from datetime import UTC, datetime

import redis
from celery.signals import worker_ready, worker_shutdown
from celery.worker import state
from celery.worker.consumer import Consumer

from api_schemas.admin import ActiveTask, WorkerStatus
from services.settings import get_settings
from services.store.connection import redis_client
from services.store.workers import HEARTBEAT_INTERVAL_S, WorkerRegistry

log = logging.getLogger(__name__)


class Heartbeat:
    """Beats for one worker until ``stop``."""

    def __init__(self, registry: WorkerRegistry, name: str, queues: list[str], concurrency: int) -> None:
        self.registry, self.name, self.queues, self.concurrency = registry, name, queues, concurrency
        self.started_at = datetime.now(UTC)
        self.stopped = threading.Event()
        self.thread = threading.Thread(target=self._run, name="heartbeat", daemon=True)

    def status(self) -> WorkerStatus:
        return WorkerStatus(
            name=self.name,
            pid=os.getpid(),
            queues=self.queues,
            concurrency=self.concurrency,
            started_at=self.started_at,
            seen_at=datetime.now(UTC),
            active=_active_tasks(),
        )

    def _run(self) -> None:
        while not self.stopped.is_set():
            try:
                self.registry.beat(self.status())
            except redis.RedisError as exc:
                log.warning("heartbeat not written: %s", exc)
            self.stopped.wait(HEARTBEAT_INTERVAL_S)

    def stop(self) -> None:
        self.stopped.set()
        self.thread.join(HEARTBEAT_INTERVAL_S)
        try:
            self.registry.remove(self.name)
        except redis.RedisError as exc:
            log.warning("heartbeat not removed: %s", exc)


def _active_tasks() -> list[ActiveTask]:
    """The requests the pool is running; the main thread may change the set meanwhile."""
    for _ in range(3):
        try:
            requests = list(state.active_requests)
            break
        except RuntimeError:  # the set changed size while it was copied
            continue
    else:
        return []
    return [
        ActiveTask(task=r.name, job_id=r.args[0] if r.args and isinstance(r.args[0], str) else None) for r in requests
    ]


_heartbeat: Heartbeat | None = None


@worker_ready.connect
def _start(sender: Consumer, **_: object) -> None:
    global _heartbeat
    settings = get_settings()
    queues = sorted(q.name for q in sender.task_consumer.queues)
    _heartbeat = Heartbeat(
        WorkerRegistry(redis_client(settings), settings.key_prefix),
        sender.hostname,
        queues,
        sender.controller.concurrency,
    )
    _heartbeat.thread.start()


@worker_shutdown.connect
def _stop(**_: object) -> None:
    if _heartbeat is not None:
        _heartbeat.stop()
