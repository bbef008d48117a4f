"""A gateway (uvicorn subprocess) on the session's Valkey, shared by the gateway tests. No worker
runs here, so submitted jobs stay queued."""

import uuid

import pytest

from services.gateway.apikeys import KeyRegistry
from services.settings import Settings
from services.store.connection import redis_client
from tests.support.processes import Gateway, service_env, settings_for


@pytest.fixture(scope="session")
def storage(tmp_path_factory):
    return tmp_path_factory.mktemp("artifacts")


@pytest.fixture(scope="session")
def settings(valkey, storage) -> Settings:
    """The settings the gateway runs with, for tests that reach into its stores."""
    return settings_for(service_env(valkey.url(), storage))


@pytest.fixture(scope="session")
def gateway(valkey, storage, tmp_path_factory):
    server = Gateway(service_env(valkey.url(), storage), tmp_path_factory.mktemp("gateway") / "gateway.log").start()
    yield server
    server.stop()


@pytest.fixture
def new_tenant(gateway, settings):
    """A fresh tenant with its own key (made like the CLI does), so listings start empty."""
    registry = KeyRegistry(redis_client(settings), settings)

    def make(admin: bool = False):
        tenant = "t-" + uuid.uuid4().hex[:12]
        return tenant, gateway.client(token=registry.add(tenant, admin=admin))

    return make
