"""``GET /metrics``: the Prometheus text format, with the figures the gateway and the workers
keep in Redis."""

import re
import uuid

from services.store.connection import redis_client
from services.store.metrics import MetricsStore
from tests.support.images import encode

SAMPLE = re.compile(r'^([a-z_]+)(\{(?:[a-z_]+="[^"\\]*",?)*\})? (-?[0-9.e+-]+|\+Inf|NaN)$')


def scrape(gateway) -> dict[tuple[str, frozenset], float]:
    """The samples of one scrape, by (name, labels); fails on any malformed line."""
    with gateway.client(tenant=None) as client:
        response = client.get("/metrics")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/plain; version=0.0.4")
    samples = {}
    for line in response.text.splitlines():
        if line.startswith("#"):
            assert re.match(r"^# (HELP|TYPE) [a-z_]+ .+$", line), line
            continue
        match = SAMPLE.match(line)
        assert match, f"not a Prometheus sample: {line!r}"
        labels = frozenset(re.findall(r'([a-z_]+)="([^"]*)"', match.group(2) or ""))
        samples[match.group(1), labels] = float(match.group(3))
    return samples


def test_jobs_and_queue_depth(new_tenant, gateway):
    before = scrape(gateway)
    _, client = new_tenant()
    with client:
        response = client.post("/v1/jobs", files={"image": ("a.jpg", encode("JPEG"))}, data={"garment": "tshirt"})
    assert response.status_code == 202
    after = scrape(gateway)
    queued, depth = (
        ("gd_jobs", frozenset({("status", "queued")})),
        ("gd_queue_depth", frozenset({("queue", "digitize")})),
    )
    # No worker runs in the gateway tests: the job stays queued and its task waits.
    assert after[queued] == before[queued] + 1
    assert after[depth] == before[depth] + 1
    assert ("gd_queue_depth", frozenset({("queue", "webhooks")})) in after
    assert all(("gd_jobs", frozenset({("status", s)})) in after for s in ("running", "succeeded", "failed", "canceled"))


def test_stage_durations_and_webhook_attempts(gateway, settings):
    metrics = MetricsStore(redis_client(settings), settings.key_prefix)
    stage = "stage_" + uuid.uuid4().hex[:8]
    metrics.observe_stages({stage: 20.0})  # 0.02 s
    metrics.observe_stages({stage: 700.0})
    before = scrape(gateway).get(("gd_webhook_attempts_total", frozenset({("state", "delivered")})), 0)
    metrics.count_webhook_attempt("delivered")
    samples = scrape(gateway)

    def bucket(le: str) -> float:
        return samples["gd_stage_duration_seconds_bucket", frozenset({("stage", stage), ("le", le)})]

    assert (bucket("0.01"), bucket("0.025"), bucket("0.5"), bucket("1"), bucket("+Inf")) == (0, 1, 1, 2, 2)
    assert samples["gd_stage_duration_seconds_count", frozenset({("stage", stage)})] == 2
    assert abs(samples["gd_stage_duration_seconds_sum", frozenset({("stage", stage)})] - 0.72) < 1e-9
    assert samples["gd_webhook_attempts_total", frozenset({("state", "delivered")})] == before + 1


def test_with_a_token_metrics_needs_it_and_production_needs_a_token(valkey, storage, tmp_path):
    from services.settings import Settings
    from tests.support.processes import Gateway, service_env

    server = Gateway(service_env(valkey.url(), storage, GD_METRICS_TOKEN="scrape-me"), tmp_path / "gw.log").start()
    try:
        with server.client(None) as anonymous:
            refused = anonymous.get("/metrics")
            assert refused.status_code == 401 and refused.headers["content-type"] == "application/problem+json"
            assert anonymous.get("/metrics", headers={"Authorization": "Bearer wrong"}).status_code == 401
            assert anonymous.get("/metrics", headers={"Authorization": "Bearer scrape-me"}).status_code == 200
    finally:
        server.stop()
    import pytest

    from services.gateway.app import create_app

    with pytest.raises(ValueError, match="GD_METRICS_TOKEN"):
        create_app(Settings(environment="production", redis_url=valkey.url()))
