"""A Valkey server for the delivery tests."""

import pytest

from tests.support.processes import Valkey


@pytest.fixture(scope="session")
def valkey(tmp_path_factory):
    server = Valkey(tmp_path_factory.mktemp("valkey-webhooks")).start()
    yield server
    server.stop()
