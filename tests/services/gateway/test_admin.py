"""The dashboard's pages and its admin API (``GET /v1/admin/overview``), and the worker
heartbeats the overview lists."""

import uuid
from datetime import UTC, datetime, timedelta

from api_schemas.admin import ActiveTask, WorkerStatus
from services.gateway.problems import MEDIA_TYPE
from services.store.connection import redis_client
from services.store.workers import WorkerRegistry
from tests.support.images import encode


def test_pages_and_their_scripts_are_served(gateway):
    with gateway.client(tenant=None) as client:
        for path in ("/admin", "/admin/jobs/01JF2W3K5V6Q9R8T7Y6X5W4V3U"):
            page = client.get(path)
            assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
            policy = page.headers["content-security-policy"]
            assert "default-src 'self'" in policy and "frame-ancestors 'none'" in policy
            assert 'id="login"' in page.text
        for path in (
            "/admin/static/jobs.js",
            "/admin/static/job.js",
            "/admin/static/api.js",
            "/admin/vendor/model-viewer.min.js",
        ):
            script = client.get(path)
            assert script.status_code == 200 and "javascript" in script.headers["content-type"], path
        assert client.get("/admin/static/dashboard.css").headers["content-type"].startswith("text/css")


def test_the_overview_needs_an_admin_key(gateway):
    with gateway.client(tenant=None) as anonymous:
        assert anonymous.get("/v1/admin/overview").status_code == 401
    with gateway.client("acme") as tenant:
        refused = tenant.get("/v1/admin/overview")
    assert refused.status_code == 403 and refused.headers["content-type"] == MEDIA_TYPE
    assert refused.json()["type"] == "urn:garment-digitizer:problem:forbidden"


def test_the_overview_counts_queued_jobs(gateway, new_tenant):
    with gateway.client("ops") as admin:
        before = admin.get("/v1/admin/overview").json()
        _, client = new_tenant()
        with client:
            assert client.post("/v1/jobs", files={"image": ("a.jpg", encode("JPEG"))}).status_code == 202
        after = admin.get("/v1/admin/overview").json()
    # No worker runs in the gateway tests: the job stays queued and its task waits.
    assert after["jobs"]["queued"] == before["jobs"]["queued"] + 1
    assert after["queues"]["waiting"]["digitize"] == before["queues"]["waiting"]["digitize"] + 1
    assert after["workers"] == [] and after["heartbeat_ttl_s"] > 0


def test_the_registry_lists_recent_heartbeats_only(settings):
    registry = WorkerRegistry(redis_client(settings), f"test-{uuid.uuid4().hex[:8]}:", ttl_s=15)
    now = datetime.now(UTC)

    def status(name: str, seen_at: datetime) -> WorkerStatus:
        return WorkerStatus(
            name=name,
            pid=1,
            queues=["digitize"],
            concurrency=2,
            started_at=now,
            seen_at=seen_at,
            active=[ActiveTask(task="digitize.run", job_id="01JF2W3K5V6Q9R8T7Y6X5W4V3U")],
        )

    registry.beat(status("celery@b", now))
    registry.beat(status("celery@a", now))
    registry.beat(status("celery@old", now - timedelta(seconds=20)))  # silent for longer than the TTL
    assert [w.name for w in registry.alive()] == ["celery@a", "celery@b"]
    assert registry.alive()[0].active[0].job_id == "01JF2W3K5V6Q9R8T7Y6X5W4V3U"
    registry.remove("celery@a")
    assert [w.name for w in registry.alive()] == ["celery@b"]
