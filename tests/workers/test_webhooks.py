"""Webhooks through the real service: the worker ends the job, queues the event on the
webhooks queue, and beat's scan retries an endpoint that was down."""

import json

import pytest

from services.store.connection import redis_client
from services.webhooks.secrets import SecretStore
from services.webhooks.signing import sign
from tests.support.images import encode
from tests.support.processes import wait_until
from tests.support.receiver import Receiver


@pytest.fixture(scope="module")
def stack(stack_factory, tmp_path_factory):
    return stack_factory(
        queues="digitize,webhooks",
        beat=True,
        GD_LANDMARK_MODEL=str(tmp_path_factory.mktemp("models") / "landmarks.onnx"),
        GD_WEBHOOK_ALLOW_NETWORKS="127.0.0.0/8",
        GD_WEBHOOK_RETRY_BASE_S="0.5",
        GD_WEBHOOK_SCAN_INTERVAL_S="0.5",
    )


def delivered(client, job_id: str, state: str = "delivered"):
    def check():
        webhook = client.get(f"/v1/jobs/{job_id}").json()["webhook"]
        return webhook if webhook and webhook["state"] == state else None

    return wait_until(check, 60, f"the webhook of job {job_id} to be {state}", interval=0.1)


def test_the_failed_event_arrives_signed_after_retries(stack):
    """The endpoint answers 503 twice, then 200: three attempts on the job's delivery log."""
    with Receiver() as endpoint, stack.gateway.client() as client:
        endpoint.answers.extend([(503, {}), (503, {})])
        response = client.post(
            "/v1/jobs",
            files={"image": ("a.jpg", encode("JPEG"))},
            data={"garment": "tshirt", "webhook_url": endpoint.url()},
        )
        job_id = response.json()["id"]
        webhook = delivered(client, job_id)
    assert webhook["event"] == "job.failed"
    assert [a["status_code"] for a in webhook["attempts"]] == [503, 503, 200]
    secret = SecretStore(redis_client(stack.settings), stack.settings.key_prefix).get("acme")
    last = endpoint.requests[-1]
    assert last.headers["webhook-signature"] == sign(
        secret, last.headers["webhook-id"], int(last.headers["webhook-timestamp"]), last.body
    )
    event = json.loads(last.body)
    assert event["type"] == "job.failed" and event["data"]["id"] == job_id
    assert event["data"]["error"]["code"] == "model-missing"


def test_a_batch_sends_its_jobs_events_then_batch_completed(stack):
    manifest = {"items": [{"sku": f"S{i}", "image_url": f"http://127.0.0.1:9/{i}.jpg"} for i in range(2)]}
    with Receiver() as endpoint, stack.gateway.client() as client:
        batch = client.post("/v1/batches", json=manifest | {"webhook_url": endpoint.url()}).json()

        def completed():
            view = client.get(f"/v1/batches/{batch['id']}").json()
            return view if view["webhook"] and view["webhook"]["state"] == "delivered" else None

        view = wait_until(completed, 90, "batch.completed to be delivered", interval=0.2)
        wait_until(lambda: len(endpoint.requests) >= 3, 30, "the jobs' events")
    events = [json.loads(r.body) for r in endpoint.requests]
    assert sorted(e["type"] for e in events) == ["batch.completed", "job.failed", "job.failed"]
    done = next(e for e in events if e["type"] == "batch.completed")
    assert done["data"]["id"] == batch["id"] and done["data"]["counts"] == {"failed": 2} == view["counts"]
    assert {e["data"]["batch_id"] for e in events if e["type"] == "job.failed"} == {batch["id"]}
