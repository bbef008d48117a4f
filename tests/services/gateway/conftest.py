"""Gateway test helpers; the gateway itself (no worker, so submitted jobs stay queued) is in
tests/conftest.py, shared with the benchmark tests."""

import uuid

import pytest

from services.gateway.apikeys import KeyRegistry
from services.store.connection import redis_client


@pytest.fixture
def new_tenant(gateway, settings):
    """A fresh tenant with its own key (made like the CLI does), so listings start empty."""
    registry = KeyRegistry(redis_client(settings), settings)

    def make(admin: bool = False):
        tenant = "t-" + uuid.uuid4().hex[:12]
        return tenant, gateway.client(token=registry.add(tenant, admin=admin))

    return make
