"""The Python client against a real gateway (no worker: jobs stay queued until canceled), and
its retries and webhook verification against a scripted endpoint on 127.0.0.1."""

import json
import time
from datetime import UTC, datetime

import pytest

from api_schemas.jobs import JobPublic
from services.client import ApiError, Client, InvalidWebhook, verify_webhook
from services.webhooks.signing import headers as signed_headers
from services.webhooks.signing import new_secret
from tests.support.images import encode
from tests.support.processes import KEYS
from tests.support.receiver import Receiver


@pytest.fixture
def client(gateway):
    with Client(gateway.base_url, KEYS["acme"]) as api:
        yield api


def test_a_job_is_submitted_read_canceled_and_deleted(client, tmp_path):
    photo = tmp_path / "tee.jpg"
    photo.write_bytes(encode("JPEG"))
    job = client.submit(photo, garment="top", metadata={"sku": "TS-1"}, options={"atlas_size": 512})
    assert job.status == "queued" and job.metadata == {"sku": "TS-1"} and job.options.atlas_size == 512
    again = client.submit(photo, garment="top", metadata={"sku": "TS-1"}, idempotency_key="k-1")
    assert client.submit(photo, garment="top", metadata={"sku": "TS-1"}, idempotency_key="k-1").id == again.id
    assert client.job(job.id).id == job.id
    assert client.cancel(job.id).status == "canceled"
    assert client.wait(job.id, timeout=5).status == "canceled"
    written = client.download(client.job(job.id), tmp_path / "out", inputs=True)
    assert [p.name for p in written] == ["input_image"] and written[0].read_bytes() == photo.read_bytes()
    assert client.delete(job.id).deleted_at
    with pytest.raises(ApiError) as missing:
        client.job("01ARZ3NDEKTSV4RRFFQ69G5FAV")
    assert missing.value.status == 404 and missing.value.code == "job-not-found"
    with pytest.raises(ValueError, match="exactly one"):
        client.submit(photo, image_url="https://cdn.example/a.jpg")


def test_a_batch_is_submitted_waited_on_and_exported(client):
    batch = client.submit_batch([{"sku": "A", "image_url": "https://cdn.invalid/a.jpg"}], idempotency_key="b-1")
    again = client.submit_batch([{"sku": "A", "image_url": "https://cdn.invalid/a.jpg"}], idempotency_key="b-1")
    assert again.id == batch.id
    done = client.wait_batch(batch.id, timeout=5)
    assert done.done and done.counts == {"rejected": 1} and done.items == []
    assert client.batch(batch.id).items[0].sku == "A"
    (row,) = client.batch_results(batch.id)
    assert row.sku == "A" and row.status == "rejected"
    assert client.batch_csv(batch.id).splitlines()[1].startswith("A,,rejected")
    assert client.cancel_batch(batch.id).done


def queued_job(job_id: str) -> JobPublic:
    now = datetime.now(UTC)
    return JobPublic(id=job_id, tenant="acme", status="queued", garment="auto", created_at=now, updated_at=now)


def test_busy_answers_are_retried_with_the_same_idempotency_key():
    with Receiver() as endpoint, Client(endpoint.url(""), "key") as api:
        endpoint.answers.extend(
            [
                (503, {"Retry-After": "0"}),
                (429, {"Retry-After": "0"}),
                (202, {"content-type": "application/json"}, queued_job("J1").model_dump_json().encode()),
            ]
        )
        assert api.submit(b"photo").id == "J1"
        assert len({r.headers["idempotency-key"] for r in endpoint.requests}) == 1 and len(endpoint.requests) == 3
        api.retries = 0
        problem = {"type": "https://errors.example/queue-unavailable", "title": "Busy", "detail": "retry later"}
        endpoint.answers.append((503, {"content-type": "application/problem+json"}, json.dumps(problem).encode()))
        with pytest.raises(ApiError) as busy:
            api.submit(b"photo")
    assert busy.value.status == 503 and busy.value.code == "queue-unavailable"


def test_webhooks_are_verified_with_either_secret_of_a_rotation():
    old, new = new_secret(), new_secret()
    body = json.dumps({"type": "job.succeeded", "data": {"id": "J1"}}).encode()
    now = int(time.time())
    sent = signed_headers([new, old], "msg_J1_job.succeeded", now, body)
    assert verify_webhook(old, sent, body)["data"]["id"] == "J1"
    assert verify_webhook([new_secret(), new], {k.upper(): v for k, v in sent.items()}, body)["type"] == "job.succeeded"
    with pytest.raises(InvalidWebhook, match="no signature"):
        verify_webhook(new_secret(), sent, body)
    with pytest.raises(InvalidWebhook, match="no signature"):
        verify_webhook(old, sent, body + b" ")
    with pytest.raises(InvalidWebhook, match="away"):
        verify_webhook(old, sent, body, now=now + 3600)
    with pytest.raises(InvalidWebhook, match="missing"):
        verify_webhook(old, {}, body)


def test_the_command_line_submits_a_photo_and_a_manifest(gateway, tmp_path, capsys):
    from services.client import main

    photo = tmp_path / "tee.jpg"
    photo.write_bytes(encode("JPEG"))
    assert main(["--url", gateway.base_url, "--key", KEYS["acme"], "submit", str(photo), "--garment", "top"]) == 0
    assert capsys.readouterr().out.split()[2] == "queued"
    manifest = tmp_path / "manifest.json"
    manifest.write_text(json.dumps([{"sku": "A", "image_url": "https://cdn.invalid/a.jpg"}]))
    out = tmp_path / "results.csv"
    assert main(["--url", gateway.base_url, "--key", KEYS["acme"], "batch", str(manifest), "--csv", str(out)]) == 0
    assert out.read_text().splitlines()[1].startswith("A,,rejected")
    assert main(["--url", gateway.base_url, "--key", "wrong", "submit", str(photo)]) == 1
    assert "401" in capsys.readouterr().err


def test_the_example_receiver_verifies_signatures(tmp_path):
    import subprocess
    import sys

    import httpx

    from services.run import free_port
    from tests.support.processes import wait_until

    secret, port = new_secret(), free_port()
    receiver = subprocess.Popen(
        [sys.executable, "-m", "services.client", "receive", "--port", str(port), "--secret", secret],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        url = f"http://127.0.0.1:{port}/"

        def up() -> bool:
            try:
                return httpx.post(url, content=b"{}").status_code == 400
            except httpx.TransportError:
                return False

        wait_until(up, 20, "the receiver to listen")
        body = json.dumps({"type": "job.succeeded", "data": {"id": "J1", "status": "succeeded"}}).encode()
        signed = signed_headers(secret, "msg_J1_job.succeeded", int(time.time()), body)
        assert httpx.post(url, content=body, headers=signed).status_code == 204
        assert (
            httpx.post(url, content=body, headers=signed_headers(new_secret(), "m", int(time.time()), body)).status_code
            == 400
        )
    finally:
        receiver.terminate()
        out, _ = receiver.communicate(timeout=10)
    assert "job.succeeded J1 succeeded" in out and "refused: no signature matches" in out
