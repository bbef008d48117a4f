"""Real Celery workers without the landmark model: the reasons jobs fail, the attempt cap,
cancel, and recovery after Redis restarts."""

import threading
import time

import pytest
import redis

from api_schemas.jobs import ArtifactEntry, InputArtifact, JobStatus
from services.gateway.queue import JobQueue
from services.store.artifacts import LocalArtifactStore
from services.store.connection import redis_client, retries_within
from services.store.jobs import JobRecord, JobStore
from tests.support.images import encode
from tests.support.processes import Valkey, free_port, wait_for_status, wait_until
from workers.celery_app import make_celery
from workers.queues import broker_config

JPEG = encode("JPEG")


@pytest.fixture(scope="module")
def stack(stack_factory, tmp_path_factory):
    missing = tmp_path_factory.mktemp("models") / "landmarks.onnx"
    return stack_factory(GD_LANDMARK_MODEL=str(missing))


def stored_job(stack, **fields) -> JobRecord:
    """A job put straight into the store, as the gateway leaves it (plus ``fields``), queued."""
    store = JobStore(redis_client(stack.settings), stack.settings.key_prefix, stack.settings.job_retention_s)
    entry = ArtifactEntry(name=InputArtifact.image, content_type="image/jpeg", size=len(JPEG))
    record = store.new_record("acme", "tshirt", artifacts=[entry], **fields)
    LocalArtifactStore(stack.settings.storage_dir).put(record.id, InputArtifact.image, JPEG)
    return store.create(record)


def test_without_the_model_a_job_fails_with_the_reason(stack):
    with stack.gateway.client() as client:
        job = client.post("/v1/jobs", files={"image": ("a.jpg", JPEG)}, data={"garment": "tshirt"}).json()
        done = wait_for_status(client, job["id"], {"failed", "succeeded"}, timeout=30)
    assert done["status"] == "failed" and done["attempts"] == 1 and done["stage"] is None
    assert done["error"]["code"] == "model-missing"
    assert "landmarks.onnx is missing" in done["error"]["detail"]
    assert "make train-landmarks" in done["error"]["detail"]


def test_a_job_whose_worker_died_three_times_fails(stack):
    """Three deliveries already started and died with their worker (the attempt counter
    says so); the fourth fails the job instead of running it again."""
    record = stored_job(stack, status=JobStatus.running, attempts=3)
    JobQueue(stack.settings).enqueue(record.id)
    with stack.gateway.client() as client:
        done = wait_for_status(client, record.id, {"failed", "succeeded"}, timeout=30)
    assert done["error"]["code"] == "worker-lost" and "started 3 times" in done["error"]["detail"]
    assert done["attempts"] == 3


def test_a_canceled_job_is_not_run(stack):
    record = stored_job(stack)
    with stack.gateway.client() as client:
        assert client.post(f"/v1/jobs/{record.id}/cancel").json()["status"] == "canceled"
        JobQueue(stack.settings).enqueue(record.id)
        # The worker takes the message and leaves the job alone.
        wait_until(
            lambda: f"job {record.id} is canceled; not running it" in stack.worker.output(),
            30,
            "the worker to skip the canceled job",
        )
        job = client.get(f"/v1/jobs/{record.id}").json()
    assert job["status"] == "canceled" and job["attempts"] == 0


def test_celery_settings(stack):
    conf = make_celery(stack.settings).conf
    assert conf.task_serializer == "json" and conf.accept_content == ["json"]
    assert conf.task_acks_late and conf.task_reject_on_worker_lost and conf.worker_prefetch_multiplier == 1
    assert conf.broker_transport_options["visibility_timeout"] > conf.task_time_limit > conf.task_soft_time_limit
    assert conf.task_routes["digitize.run"] == {"queue": "digitize"}
    assert conf.task_routes["webhooks.*"] == {"queue": "webhooks"}
    # A broker outage never ends the worker, nor the task it runs (see test_redis_outage.py).
    assert conf.broker_connection_retry and conf.broker_connection_max_retries is None
    assert conf.worker_cancel_long_running_tasks_on_connection_loss is False
    # The gateway's producer (no Celery app module) sends with the workers' broker settings.
    producer = JobQueue(stack.settings).celery.conf
    assert all(producer[name] == conf[name] for name in broker_config(stack.settings))


def test_the_job_stores_wait_for_redis_the_workers_longer(stack):
    """Against a port where nothing listens: a worker's client retries for about
    ``worker_store_wait_s``, the gateway's for about ``gateway_store_wait_s``."""
    down = stack.settings.model_copy(
        update={
            "redis_url": f"redis://127.0.0.1:{free_port()}/0",
            "worker_store_wait_s": 1.5,
            "gateway_store_wait_s": 0.5,
        }
    )
    for patient, low, high in ((True, 1.5, 3.0), (False, 0.5, 1.2)):
        started = time.monotonic()
        with pytest.raises(redis.ConnectionError):
            redis_client(down, patient=patient).ping()
        assert low <= time.monotonic() - started < high, patient
    assert retries_within(0) == 0 and retries_within(0.1) == 1 and retries_within(60) == 63


def test_the_gateways_job_store_rides_out_a_restart_within_its_wait(tmp_path, stack):
    """A server that comes up while the gateway's client waits answers the same call."""
    valkey = Valkey(tmp_path / "valkey")
    settings = stack.settings.model_copy(update={"redis_url": valkey.url(), "gateway_store_wait_s": 5.0})
    starter = threading.Timer(0.5, valkey.start)
    starter.start()
    try:
        started = time.monotonic()
        assert redis_client(settings).ping()
        assert 0.4 < time.monotonic() - started < 5.0
    finally:
        starter.join()
        valkey.stop()


def test_service_recovers_after_redis_restarts(stack):
    stack.valkey.stop()
    with stack.gateway.client() as client:
        assert client.get("/readyz").status_code == 503
        assert client.get("/readyz").headers["content-type"] == "application/problem+json"
        down = client.post("/v1/jobs", files={"image": ("a.jpg", JPEG)})
        assert down.status_code == 503 and down.json()["type"].endswith(":store-unavailable")
        stack.valkey.start()  # same port, empty: nothing was persisted
        wait_until(lambda: client.get("/readyz").status_code == 200, 30, "the gateway to be ready again")
        job = client.post("/v1/jobs", files={"image": ("a.jpg", JPEG)}).json()
        # The worker reconnected to the broker and consumes again.
        done = wait_for_status(client, job["id"], {"failed", "succeeded"}, timeout=60)
    assert done["error"]["code"] == "model-missing"
