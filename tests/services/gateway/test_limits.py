"""Per-tenant limits over real HTTP, on a gateway of their own (small limits, a fresh key
prefix): the queued-jobs cap, then the rate limit, each a 429 problem with ``Retry-After``
and the ``RateLimit`` fields; another tenant is not affected."""

import uuid

import pytest

from tests.support.images import encode
from tests.support.processes import Gateway, service_env


@pytest.fixture(scope="module")
def limited(valkey, storage, tmp_path_factory):
    env = service_env(
        valkey.url(),
        storage,
        GD_KEY_PREFIX=f"limits-{uuid.uuid4().hex[:6]}:",
        GD_RATE_LIMIT_JOBS="3",
        GD_RATE_LIMIT_WINDOW_S="3600",
        GD_MAX_QUEUED_JOBS="2",
    )
    server = Gateway(env, tmp_path_factory.mktemp("limited") / "gateway.log").start()
    yield server
    server.stop()


def submit(client):
    return client.post("/v1/jobs", files={"image": ("a.jpg", encode("JPEG"), "image/jpeg")})


def test_the_queue_cap_then_the_rate_limit_answer_429_for_one_tenant_only(limited):
    with limited.client("acme") as acme, limited.client("globex") as globex:
        first, second = submit(acme), submit(acme)
        assert first.status_code == second.status_code == 202
        assert first.headers["RateLimit-Policy"] == '"jobs";q=3;w=3600'
        assert first.headers["RateLimit"].startswith('"jobs";r=2;t=')
        assert second.headers["RateLimit"].startswith('"jobs";r=1;t=')
        full = submit(acme)
        assert full.status_code == 429 and full.headers["content-type"] == "application/problem+json"
        assert full.json()["type"].endswith(":too-many-queued-jobs") and full.headers["Retry-After"] == "30"
        assert "2 of your jobs are waiting" in full.json()["detail"]
        limited_answer = submit(acme)
        assert limited_answer.status_code == 429 and limited_answer.json()["type"].endswith(":rate-limited")
        assert 0 < int(limited_answer.headers["Retry-After"]) <= 3600
        assert limited_answer.headers["RateLimit"].startswith('"jobs";r=0;t=')
        assert submit(globex).status_code == 202
