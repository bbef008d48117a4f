"""Shared fixtures: a few real synthetic samples, rendered once per test session, a Valkey
server for the gateway and store tests, and an S3-compatible server (s3rver) for the tests
that keep artifacts in a bucket."""

import pytest

from services.factory.synth.dataset import DatasetSplit, write_dataset
from services.settings import Settings
from tests.support.processes import Gateway, S3rver, Valkey, service_env, settings_for
from tests.support.synthetic import dataset_args

S3_BUCKET = "gd-artifacts"


@pytest.fixture(scope="session")
def photos(tmp_path_factory) -> DatasetSplit:
    """Four on-model photos at 384x512 with their ground truth."""
    root = tmp_path_factory.mktemp("photos")
    write_dataset(dataset_args(root, "test", 4, seed=5, width=384, height=512))
    return DatasetSplit(root, "test")


@pytest.fixture(scope="session")
def s3_server(tmp_path_factory):
    """s3rver on a free loopback port with the bucket ``S3_BUCKET``; each test takes a key
    prefix of its own. Skips the test when the server cannot start (node_modules missing)."""
    server = S3rver(tmp_path_factory.mktemp("s3rver"), S3_BUCKET)
    try:
        server.start()
    except (RuntimeError, TimeoutError) as exc:
        server.stop()
        pytest.skip(f"the S3-compatible test server (s3rver) cannot start: {exc}")
    yield server
    server.stop()


@pytest.fixture(scope="session")
def valkey(tmp_path_factory):
    """A real Valkey server for the session (the worker tests start their own per module)."""
    server = Valkey(tmp_path_factory.mktemp("valkey")).start()
    yield server
    server.stop()


@pytest.fixture(scope="session")
def storage(tmp_path_factory):
    return tmp_path_factory.mktemp("artifacts")


@pytest.fixture(scope="session")
def settings(valkey, storage) -> Settings:
    """The settings the gateway runs with, for tests that reach into its stores."""
    return settings_for(service_env(valkey.url(), storage))


@pytest.fixture(scope="session")
def gateway(valkey, storage, tmp_path_factory):
    """A gateway (uvicorn subprocess) on the session's Valkey; no worker runs, so jobs stay queued."""
    server = Gateway(service_env(valkey.url(), storage), tmp_path_factory.mktemp("gateway") / "gateway.log").start()
    yield server
    server.stop()
