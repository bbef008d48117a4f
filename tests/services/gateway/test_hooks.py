"""The tenant's webhook settings over real HTTP: the secret and its rotation with an overlap in
which events carry both signatures, a test event to a real receiver, and re-enabling a URL."""

import uuid

import pytest

from services.webhooks.signing import sign
from tests.support.processes import Gateway, service_env
from tests.support.receiver import Receiver


@pytest.fixture(scope="module")
def hooks_gateway(valkey, storage, tmp_path_factory):
    env = service_env(
        valkey.url(), storage, GD_KEY_PREFIX=f"hooks-{uuid.uuid4().hex[:6]}:", GD_WEBHOOK_ALLOW_NETWORKS="127.0.0.0/8"
    )
    server = Gateway(env, tmp_path_factory.mktemp("hooks") / "gateway.log").start()
    yield server
    server.stop()


def test_rotation_keeps_the_previous_secret_signing_and_the_test_event_proves_it(hooks_gateway):
    with hooks_gateway.client() as client, Receiver() as receiver:
        first = client.get("/v1/webhooks/secret").json()
        assert first["secret"].startswith("whsec_") and first["previous_valid_until"] is None
        assert client.get("/v1/webhooks/secret").json() == first  # stable until rotated
        rotated = client.post("/v1/webhooks/secret/rotate").json()
        assert rotated["secret"] != first["secret"] and rotated["previous_valid_until"] is not None
        assert client.get("/v1/webhooks/secret").json() == rotated
        result = client.post("/v1/webhooks/test", json={"url": receiver.url()}).json()
        assert result["delivered"] is True and result["status_code"] == 200, result
        (request,) = receiver.requests
        msg_id, timestamp = request.headers["webhook-id"], int(request.headers["webhook-timestamp"])
        signatures = request.headers["webhook-signature"].split(" ")
        assert signatures == [sign(s, msg_id, timestamp, request.body) for s in (rotated["secret"], first["secret"])]
        assert b'"webhook.test"' in request.body
    with hooks_gateway.client("globex") as other:  # another tenant, another secret
        assert other.get("/v1/webhooks/secret").json()["secret"] not in (first["secret"], rotated["secret"])


def test_a_test_event_to_a_refused_or_failing_url_says_why(hooks_gateway):
    with hooks_gateway.client() as client, Receiver() as receiver:
        receiver.answers.append((500, {}))
        failing = client.post("/v1/webhooks/test", json={"url": receiver.url()}).json()
        assert failing["delivered"] is False and failing["status_code"] == 500 and "500" in failing["error"]
        private = client.post("/v1/webhooks/test", json={"url": "http://10.1.2.3/hook"}).json()
        assert private["delivered"] is False and private["status_code"] is None and "BlockedTarget" in private["error"]
        assert client.post("/v1/webhooks/test", json={"url": "not a url"}).status_code == 422


def test_a_url_disabled_by_410_can_be_enabled_again(hooks_gateway, settings):
    import redis

    url = "https://hooks.example.com/gone"
    key = f"{hooks_gateway_prefix(hooks_gateway)}webhooks:disabled:acme"
    client_redis = redis.Redis.from_url(settings.redis_url)
    client_redis.sadd(key, url)
    with hooks_gateway.client() as client:
        assert client.post("/v1/webhooks/enable", json={"url": url}).status_code == 204
    assert not client_redis.sismember(key, url)


def hooks_gateway_prefix(server: Gateway) -> str:
    return server.env["GD_KEY_PREFIX"]
