"""Batches over real HTTP without a worker (their jobs stay queued): validation of the manifest,
priority, cancel with its events, listing, tenancy."""

import pytest
import redis

from services.store.connection import redis_client
from services.store.jobs import JobStore
from tests.support.images import encode
from tests.support.processes import Gateway, service_env, settings_for
from workers.queues import (
    BATCH_PRIORITY,
    BUSY_PRIORITY,
    DIGITIZE_QUEUE,
    FAIR_SHARE,
    INTERACTIVE_PRIORITY,
    PRIORITY_STEPS,
    queue_lists,
)


@pytest.fixture(scope="module")
def local(valkey, storage, tmp_path_factory):
    """A gateway whose address guard lets 127.0.0.1 through (photos and webhooks by URL)."""
    # A key prefix of its own: the tenants' queued jobs here are this module's only.
    env = service_env(valkey.url(), storage, GD_WEBHOOK_ALLOW_NETWORKS="127.0.0.0/8", GD_KEY_PREFIX="gd-batches:")
    server = Gateway(env, tmp_path_factory.mktemp("gateway-batches") / "gateway.log").start()
    yield server, settings_for(env)
    server.stop()


def test_manifests_are_validated_and_a_batch_is_canceled(gateway):
    with gateway.client() as client:
        assert client.post("/v1/batches", json={"items": []}).status_code == 422
        too_many = {"items": [{"sku": f"S{i}", "image_url": "https://cdn.example/x.jpg"} for i in range(1001)]}
        assert client.post("/v1/batches", json=too_many).status_code == 422
        assert client.post("/v1/batches", json={"items": [{"sku": "A"}]}).status_code == 422
        # No DNS here: every public name is unresolvable, so the items are refused one by one.
        batch = client.post(
            "/v1/batches", json={"items": [{"sku": "A", "image_url": "https://cdn.invalid/a.jpg"}]}
        ).json()
        assert batch["counts"] == {"rejected": 1} and batch["done"] is True and batch["completed_at"]
        assert client.post(f"/v1/batches/{batch['id']}/cancel").json()["counts"] == {"rejected": 1}
        assert client.get("/v1/batches/01ARZ3NDEKTSV4RRFFQ69G5FAV").status_code == 404


def test_item_metadata_and_the_webhook_url_are_held_to_the_jobs_limits(gateway):
    item = {"sku": "A", "image_url": "https://cdn.invalid/a.jpg"}
    deep: dict = {}
    for _ in range(40):
        deep = {"x": deep}
    with gateway.client() as client:
        for metadata in (deep, {"blob": "x" * 20_000}):
            response = client.post("/v1/batches", json={"items": [item | {"metadata": metadata}]})
            assert response.status_code == 422 and response.headers["content-type"] == "application/problem+json"
        response = client.post("/v1/batches", json={"items": [item], "webhook_url": "http://10.0.0.1/hook"})
        assert response.status_code == 422 and response.json()["type"].endswith("webhook-url-not-allowed")


def test_batch_jobs_queue_behind_single_jobs_and_a_cancel_sends_their_events(local):
    server, settings = local
    hook = "http://127.0.0.1:9/hook"
    manifest = {"items": [{"sku": f"S{i}", "image_url": f"http://127.0.0.1:9/{i}.jpg"} for i in range(2)]}
    with server.client() as client:
        batch = client.post("/v1/batches", json=manifest | {"webhook_url": hook}).json()
        ids = [item["job_id"] for item in batch["items"]]
        assert batch["counts"] == {"queued": 2} and batch["webhook_url"] == hook and batch["completed_at"] is None
        job = client.get(f"/v1/jobs/{ids[0]}").json()
        assert job["batch_id"] == batch["id"] and job["webhook_url"] == hook
        broker = redis.Redis.from_url(settings.broker)
        lists = queue_lists(DIGITIZE_QUEUE)
        low = lists[PRIORITY_STEPS.index(BATCH_PRIORITY)]
        assert all(any(i.encode() in m for m in broker.lrange(low, 0, -1)) for i in ids)
        assert not any(i.encode() in m for i in ids for m in broker.lrange(lists[0], 0, -1))
        canceled = client.post(f"/v1/batches/{batch['id']}/cancel").json()
        assert canceled["counts"] == {"canceled": 2} and canceled["done"] and canceled["completed_at"]
        assert canceled["webhook"]["event"] == "batch.completed" and canceled["webhook"]["state"] == "pending"
        assert client.get(f"/v1/jobs/{ids[1]}").json()["webhook"]["event"] == "job.canceled"
        listed = client.get("/v1/batches", params={"limit": 1, "items": 0}).json()["items"][0]
        assert listed["id"] == batch["id"] and listed["done"] and listed["items"] == []
        assert client.get("/v1/batches", params={"tenant": "globex"}).status_code == 403
        open_ones = client.get("/v1/batches", params={"done": "false", "items": 0}).json()["items"]
        assert batch["id"] not in [b["id"] for b in open_ones]
    with server.client("ops") as admin:  # an admin key sees every tenant's batches
        assert batch["id"] in [b["id"] for b in admin.get("/v1/batches", params={"items": 0}).json()["items"]]
        assert admin.get("/v1/batches", params={"tenant": "globex"}).json()["items"] == []
    jobs = JobStore(redis_client(settings), settings.key_prefix, settings.job_retention_s)
    due = jobs.r.zrange(f"{settings.key_prefix}webhooks:due", 0, -1)
    assert f"batch:{batch['id']}".encode() in due and all(i.encode() in due for i in ids)


def test_a_tenants_backlog_queues_behind_another_tenants_first_job(local):
    server, settings = local
    broker = redis.Redis.from_url(settings.broker)
    lists = queue_lists(DIGITIZE_QUEUE)
    busy, first = lists[PRIORITY_STEPS.index(BUSY_PRIORITY)], lists[PRIORITY_STEPS.index(INTERACTIVE_PRIORITY)]
    photo = encode("JPEG")
    with server.client("acme") as acme, server.client("globex") as globex:
        backlog = [acme.post("/v1/jobs", files={"image": ("a.jpg", photo)}).json()["id"] for _ in range(FAIR_SHARE + 1)]
        theirs = globex.post("/v1/jobs", files={"image": ("a.jpg", photo)}).json()["id"]
        for job_id in backlog:
            acme.post(f"/v1/jobs/{job_id}/cancel")
        globex.post(f"/v1/jobs/{theirs}/cancel")

    def holds(name: str, job_id: str) -> bool:
        return any(job_id.encode() in m for m in broker.lrange(name, 0, -1))

    assert holds(first, backlog[0]) and holds(busy, backlog[-1])  # past acme's fair share
    assert holds(first, theirs)  # globex's first job goes before acme's backlog
