"""Each worker test module gets its own Valkey server, gateway and Celery worker."""

from dataclasses import dataclass
from pathlib import Path

import pytest

from services.settings import Settings
from tests.support.processes import Gateway, Valkey, Worker, service_env, settings_for


@dataclass
class Stack:
    valkey: Valkey
    gateway: Gateway
    worker: Worker
    env: dict[str, str]
    settings: Settings


def start_stack(root: Path, queues: str = "digitize", beat: bool = False, persistent: bool = False, **env: str):
    """Valkey (``persistent``: with an append-only file), then a gateway and a worker sharing
    its db 0 and one artifact folder."""
    valkey = Valkey(root / "valkey", persistent=persistent).start()
    environment = service_env(valkey.url(), root / "artifacts", **env)
    settings = settings_for(environment)
    gateway = Gateway(environment, root / "gateway.log").start()
    worker = Worker(environment, root / "worker.log", queues, beat).start()
    stack = Stack(valkey, gateway, worker, environment, settings)
    try:
        yield stack
    finally:
        worker.stop()
        gateway.stop()
        valkey.stop()


@pytest.fixture(scope="module")
def stack_factory(tmp_path_factory):
    """``stack_factory(**env)`` starts a stack that is stopped after the module."""
    started = []

    def make(queues: str = "digitize", beat: bool = False, persistent: bool = False, **env: str) -> Stack:
        generator = start_stack(tmp_path_factory.mktemp("stack"), queues, beat, persistent, **env)
        started.append(generator)
        return next(generator)

    yield make
    for generator in started:
        generator.close()
