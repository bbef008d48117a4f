"""The Job API over real HTTP: headers, authentication, tenancy, idempotency, listing,
cancel and artifacts; every error as problem+json."""

import json
import time
from datetime import UTC, datetime, timedelta

from api_schemas.jobs import JobError, JobStatus
from services.store.connection import redis_client
from services.store.jobs import JobStore
from tests.support.images import encode
from tests.support.processes import Gateway, free_port, service_env

PROBLEM = "application/problem+json"
JPEG = encode("JPEG")


def submit(client, garment: str = "tshirt", **headers):
    response = client.post("/v1/jobs", files={"image": ("a.jpg", JPEG)}, data={"garment": garment}, headers=headers)
    assert response.status_code in (202, 200), response.text
    return response


def test_accepted_job_headers_and_read_back(gateway):
    with gateway.client() as client:
        response = submit(client)
        job = response.json()
        assert response.status_code == 202
        assert response.headers["location"] == f"/v1/jobs/{job['id']}"
        assert int(response.headers["retry-after"]) >= 1
        assert job["tenant"] == "acme" and job["status"] == "queued" and job["attempts"] == 0
        read = client.get(response.headers["location"])
        assert read.status_code == 200 and read.json() == job
        assert "retry-after" in read.headers  # still queued: poll again later


def test_authentication(gateway):
    with gateway.client(tenant=None) as anonymous:
        response = anonymous.get("/v1/jobs")
        assert response.status_code == 401 and response.headers["content-type"] == PROBLEM
        assert response.headers["www-authenticate"].startswith("Bearer")
        assert response.json()["type"].endswith(":unauthenticated")
    with gateway.client(token="not-a-key") as stranger:
        response = stranger.post("/v1/jobs", files={"image": ("a.jpg", JPEG)})
        assert response.status_code == 401 and response.json()["type"].endswith(":invalid-api-key")


def test_another_tenants_job_is_not_found(gateway):
    with gateway.client("acme") as acme, gateway.client("globex") as globex, gateway.client("ops") as admin:
        job = submit(acme).json()
        for path in (f"/v1/jobs/{job['id']}", f"/v1/jobs/{job['id']}/artifacts/input_image"):
            response = globex.get(path)
            assert response.status_code == 404 and response.headers["content-type"] == PROBLEM
            assert response.json()["detail"] == f"there is no job {job['id']!r}"
        assert globex.post(f"/v1/jobs/{job['id']}/cancel").status_code == 404
        assert job["id"] not in [j["id"] for j in globex.get("/v1/jobs", params={"limit": 100}).json()["items"]]
        assert globex.get("/v1/jobs", params={"tenant": "acme"}).status_code == 403
        # The admin key sees every tenant.
        assert admin.get(f"/v1/jobs/{job['id']}").json()["tenant"] == "acme"
        assert job["id"] in [j["id"] for j in admin.get("/v1/jobs", params={"tenant": "acme"}).json()["items"]]


def test_unknown_ids_routes_and_methods_are_problems(gateway):
    with gateway.client() as client:
        for path in ("/v1/jobs/01ARZ3NDEKTSV4RRFFQ69G5FAV", "/v1/jobs/not-an-id", "/nowhere"):
            response = client.get(path)
            assert response.status_code == 404 and response.headers["content-type"] == PROBLEM, path
            assert response.json()["instance"] == path
        response = client.delete("/v1/jobs")
        assert response.status_code == 405 and response.headers["content-type"] == PROBLEM
        assert response.headers["allow"] == "POST" or "GET" in response.headers["allow"]
        response = client.get("/v1/jobs", params={"limit": 0})
        assert response.status_code == 422 and response.headers["content-type"] == PROBLEM
        assert response.json()["errors"][0]["loc"] == ["limit"]
        assert client.get("/v1/jobs", params={"cursor": "bogus"}).json()["type"].endswith(":invalid-cursor")


def test_idempotency_key(gateway):
    key = f"order-{time.time_ns()}"
    with gateway.client("acme") as acme, gateway.client("globex") as globex:
        first = submit(acme, **{"Idempotency-Key": key})
        again = submit(acme, **{"Idempotency-Key": key})
        assert again.json()["id"] == first.json()["id"]
        assert again.headers["idempotent-replayed"] == "true"
        assert again.headers["location"] == first.headers["location"]
        other = acme.post(
            "/v1/jobs", files={"image": ("a.jpg", JPEG)}, data={"garment": "trousers"}, headers={"Idempotency-Key": key}
        )
        assert other.status_code == 422 and other.headers["content-type"] == PROBLEM
        assert other.json()["type"].endswith(":idempotency-key-reused")
        # Keys belong to their tenant: the same key elsewhere is a new job.
        assert submit(globex, **{"Idempotency-Key": key}).json()["id"] != first.json()["id"]


def test_idempotency_keys_are_kept_a_day(gateway, settings):
    key = f"ttl-{time.time_ns()}"
    with gateway.client() as client:
        submit(client, **{"Idempotency-Key": key})
    client = redis_client(settings)
    ttls = [client.ttl(k) for k in client.scan_iter(f"{settings.key_prefix}idem:acme:*")]
    assert ttls and min(ttls) > 24 * 3600 - 60


def test_listing_filters_and_cursor(new_tenant, settings):
    tenant, client = new_tenant()
    with client:
        ids = [submit(client, garment=g).json()["id"] for g in ("tshirt", "trousers", "tshirt", "auto", "tshirt")]
        canceled = ids[2]
        assert client.post(f"/v1/jobs/{canceled}/cancel").json()["status"] == "canceled"
        everything = client.get("/v1/jobs").json()
        assert [j["id"] for j in everything["items"]] == ids[::-1] and everything["next_cursor"] is None
        # Pages of two, newest first, through the cursor.
        seen, cursor = [], None
        while True:
            page = client.get("/v1/jobs", params={"limit": 2} | ({"cursor": cursor} if cursor else {})).json()
            seen += [j["id"] for j in page["items"]]
            cursor = page["next_cursor"]
            if cursor is None:
                break
        assert seen == ids[::-1]
        tshirts = client.get("/v1/jobs", params={"garment": "tshirt"}).json()["items"]
        assert [j["id"] for j in tshirts] == [ids[4], ids[2], ids[0]]
        queued_tshirts = client.get("/v1/jobs", params={"garment": "tshirt", "status": "queued"}).json()["items"]
        assert [j["id"] for j in queued_tshirts] == [ids[4], ids[0]]
        assert [j["id"] for j in client.get("/v1/jobs", params={"status": "canceled"}).json()["items"]] == [canceled]
        middle = datetime.fromisoformat(everything["items"][2]["created_at"])
        later = client.get("/v1/jobs", params={"created_after": middle.isoformat()}).json()["items"]
        assert {j["id"] for j in later} >= {ids[2], ids[3], ids[4]} and ids[0] not in {j["id"] for j in later}
        earlier = client.get("/v1/jobs", params={"created_before": middle.isoformat()}).json()["items"]
        assert ids[2] not in {j["id"] for j in earlier} and ids[0] in {j["id"] for j in earlier}
        future = (datetime.now(UTC) + timedelta(hours=1)).isoformat()
        assert client.get("/v1/jobs", params={"created_after": future}).json()["items"] == []


def test_cancel(gateway, settings):
    store = JobStore(redis_client(settings), settings.key_prefix, settings.job_retention_s)
    with gateway.client() as client:
        queued = submit(client).json()
        response = client.post(f"/v1/jobs/{queued['id']}/cancel")
        assert response.status_code == 200
        job = response.json()
        assert job["status"] == "canceled" and job["finished_at"] is not None
        assert client.post(f"/v1/jobs/{queued['id']}/cancel").json()["status"] == "canceled"  # idempotent
        # A running job (as a worker leaves it) is asked to stop at its next stage.
        running = submit(client).json()
        assert store.start_attempt(running["id"], max_attempts=3).status == JobStatus.running
        response = client.post(f"/v1/jobs/{running['id']}/cancel")
        assert response.status_code == 202
        assert response.json()["status"] == "running" and response.json()["cancel_requested"] is True
        store.finish(running["id"], JobStatus.failed, error=JobError(code="x", detail="y"))
        response = client.post(f"/v1/jobs/{running['id']}/cancel")
        assert response.status_code == 409 and response.json()["type"].endswith(":job-finished")


def test_delete_leaves_a_tombstone_and_no_files(gateway, settings, storage):
    """A finished job: its photo, outputs, metadata and webhook URL go, its status stays with
    ``deleted_at``; a queued job is canceled and deleted; a running one answers 409; another
    tenant's job is missing; deleting twice answers the tombstone."""
    store = JobStore(redis_client(settings), settings.key_prefix, settings.job_retention_s)
    with gateway.client() as client, gateway.client("globex") as other:
        done = client.post("/v1/jobs", files={"image": ("a.jpg", JPEG)}, data={"metadata": '{"sku": "S-1"}'}).json()
        store.start_attempt(done["id"], 3)
        store.finish(done["id"], JobStatus.failed, error=JobError(code="x", detail="y"))
        assert (storage / done["id"] / "input_image").exists()
        assert other.delete(f"/v1/jobs/{done['id']}").status_code == 404
        gone = client.delete(f"/v1/jobs/{done['id']}")
        assert gone.status_code == 200, gone.text
        tomb = gone.json()
        assert tomb["status"] == "failed" and tomb["deleted_at"] is not None and tomb["error"]["code"] == "x"
        assert tomb["artifacts"] == [] and tomb["metadata"] == {} and tomb["webhook_url"] is None
        assert not (storage / done["id"]).exists()
        assert client.get(f"/v1/jobs/{done['id']}/artifacts/input_image").status_code == 404
        assert client.delete(f"/v1/jobs/{done['id']}").json() == tomb
        queued = submit(client).json()
        assert client.delete(f"/v1/jobs/{queued['id']}").json()["status"] == "canceled"
        running = submit(client).json()
        store.start_attempt(running["id"], 3)
        refused = client.delete(f"/v1/jobs/{running['id']}")
        assert refused.status_code == 409 and refused.json()["type"].endswith(":job-running")
        assert (storage / running["id"] / "input_image").exists()


def test_unknown_artifact(gateway):
    with gateway.client() as client:
        job = submit(client).json()
        response = client.get(f"/v1/jobs/{job['id']}/artifacts/atlas.png")
        assert response.status_code == 404 and response.headers["content-type"] == PROBLEM
        assert "has no artifact 'atlas.png' (it has: input_image)" in response.json()["detail"]
        assert client.get(f"/v1/jobs/{job['id']}/artifacts/..%2F..%2Fetc%2Fpasswd").status_code == 404


def test_health_and_openapi(gateway):
    with gateway.client(tenant=None) as client:
        assert client.get("/healthz").json() == {"status": "ok"}
        assert client.get("/readyz").json() == {"status": "ready"}
        schema = client.get("/openapi.json").json()
    operations = {op["operationId"]: op for path in schema["paths"].values() for op in path.values()}
    assert set(operations) == {
        "createJob",
        "listJobs",
        "getJob",
        "cancelJob",
        "retryJob",
        "redeliverWebhook",
        "deleteJob",
        "getArtifact",
        "headArtifact",
        "healthz",
        "readyz",
        "metrics",
        "adminOverview",
        "getWebhookSecret",
        "rotateWebhookSecret",
        "testWebhook",
        "enableWebhook",
        "createBatch",
        "listBatches",
        "getBatch",
        "cancelBatch",
        "getBatchResults",
    }
    for op in operations.values():
        for code, response in op["responses"].items():
            if code[0] in "45":
                assert list(response["content"]) == [PROBLEM], (op["operationId"], code)
    assert {"413", "415", "422"} <= set(operations["createJob"]["responses"])


def test_broker_down_answers_503_and_fails_the_job(valkey, storage, tmp_path):
    env = service_env(valkey.url(), storage, GD_BROKER_URL=f"redis://127.0.0.1:{free_port()}/0")
    broken = Gateway(env, tmp_path / "gateway.log").start()
    try:
        with broken.client() as client:
            started = time.monotonic()
            response = client.post("/v1/jobs", files={"image": ("a.jpg", JPEG)}, headers={"Idempotency-Key": "q-1"})
            assert time.monotonic() - started < 10
            assert response.status_code == 503 and response.headers["content-type"] == PROBLEM
            assert response.json()["type"].endswith(":queue-unavailable") and "retry-after" in response.headers
            # The key was released: the retry is a new attempt, not a replay of the failure.
            again = client.post("/v1/jobs", files={"image": ("a.jpg", JPEG)}, headers={"Idempotency-Key": "q-1"})
            assert again.status_code == 503 and "idempotent-replayed" not in again.headers
            failed = client.get("/v1/jobs", params={"status": "failed", "limit": 100}).json()["items"]
        assert sum(j["error"]["code"] == "queue-unavailable" for j in failed) == 2
    finally:
        broken.stop()


def test_a_canceled_job_with_a_webhook_gets_its_event_queued(valkey, storage, tmp_path):
    """Canceling a queued job plans ``job.canceled`` and queues its first delivery on the
    webhooks queue (no worker here: the message waits there)."""
    import redis

    env = service_env(valkey.url(), storage, GD_WEBHOOK_ALLOW_NETWORKS="127.0.0.0/8")
    server = Gateway(env, tmp_path / "gateway.log").start()
    try:
        with server.client() as client:
            response = client.post(
                "/v1/jobs", files={"image": ("a.jpg", JPEG)}, data={"webhook_url": "http://127.0.0.1:9/hook"}
            )
            job_id = response.json()["id"]
            canceled = client.post(f"/v1/jobs/{job_id}/cancel").json()
        assert canceled["status"] == "canceled"
        assert canceled["webhook"]["event"] == "job.canceled" and canceled["webhook"]["state"] == "pending"
        messages = redis.Redis.from_url(valkey.url()).lrange("webhooks", 0, -1)
        assert any(job_id.encode() in m for m in messages)
    finally:
        server.stop()


def test_a_canceled_job_is_retried_with_its_photo_and_jobs_are_found_by_metadata(gateway):
    from tests.support.images import encode

    photo = encode("JPEG")
    with gateway.client() as client:
        sku = f"RETRY-{time.time_ns()}"
        job = client.post(
            "/v1/jobs", files={"image": ("a.jpg", photo)}, data={"garment": "top", "metadata": json.dumps({"sku": sku})}
        ).json()
        assert client.post(f"/v1/jobs/{job['id']}/retry").status_code == 409  # still queued
        client.post(f"/v1/jobs/{job['id']}/cancel")
        retried = client.post(f"/v1/jobs/{job['id']}/retry")
        assert retried.status_code == 202 and retried.headers["location"].endswith(retried.json()["id"])
        again = retried.json()
        assert again["retry_of"] == job["id"] and again["status"] == "queued" and again["garment"] == "top"
        assert again["metadata"] == {"sku": sku}
        assert client.get(f"/v1/jobs/{again['id']}/artifacts/input_image").content == photo
        found = client.get("/v1/jobs", params={"meta": f"sku:{sku}", "limit": 100}).json()["items"]
        assert {j["id"] for j in found} == {job["id"], again["id"]}
        assert (
            client.get("/v1/jobs", params={"meta": f"sku:{sku}", "status": "canceled"}).json()["items"][0]["id"]
            == job["id"]
        )
        assert client.get("/v1/jobs", params={"meta": "sku"}).status_code == 422
        assert client.get("/v1/jobs", params={"meta": f"sku:{sku}-other"}).json()["items"] == []
        client.delete(f"/v1/jobs/{job['id']}")
        assert client.post(f"/v1/jobs/{job['id']}/retry").json()["type"].endswith("job-not-retryable")
        no_hook = client.post(f"/v1/jobs/{again['id']}/webhook/redeliver")
        assert no_hook.status_code == 409 and no_hook.json()["type"].endswith("no-webhook-event")
