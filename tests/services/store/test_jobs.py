"""The job store and idempotency keys against a real Valkey server."""

import json
import threading
import time
import uuid

import pytest
import redis

from api_schemas.jobs import ArtifactEntry, DeliveryState, JobError, JobStatus
from services.store.idempotency import IdempotencyStore
from services.store.ids import id_time_ms, is_job_id, lowest_id, new_id
from services.store.jobs import JobStore


@pytest.fixture
def client(valkey):
    return redis.Redis.from_url(valkey.url())


@pytest.fixture
def store(client):
    """A store under its own key prefix, so each test sees only its jobs."""
    return JobStore(client, prefix=f"test-{uuid.uuid4().hex[:8]}:", retention_s=3600)


def test_ids_sort_by_time():
    ids = [new_id(ms) for ms in (1_700_000_000_000, 1_700_000_000_001, 1_800_000_000_000)]
    assert ids == sorted(ids) and all(is_job_id(i) for i in ids)
    assert [id_time_ms(i) for i in ids] == [1_700_000_000_000, 1_700_000_000_001, 1_800_000_000_000]
    assert lowest_id(1_700_000_000_001) <= ids[1] < lowest_id(1_700_000_000_002)
    assert not is_job_id("01ARZ3NDEKTSV4RRFFQ69G5FAI")  # I is not Crockford base32


def test_record_round_trip(store):
    record = store.create(store.new_record("acme", "tshirt", metadata={"a": [1, 2]}, webhook_url="https://x.test/h"))
    assert store.get(record.id) == record
    assert store.get(new_id()) is None


def test_a_record_stored_before_the_typed_fields_still_reads(store, client):
    """A hash as the store wrote it when its structured fields were plain dicts: it reads into
    the models, and what is written back keeps the same JSON keys."""
    job_id = new_id()
    t = id_time_ms(job_id)
    artifacts = [
        {"name": "input_image", "content_type": "image/jpeg", "size": 3},
        {"name": "atlas.png", "content_type": "image/png", "size": 9},
    ]
    attempt = {"at": t + 10, "status_code": 503, "error": "the endpoint answered 503", "duration_ms": 4.2}
    webhook = {"event": "job.succeeded", "state": "pending", "attempts": [attempt], "next_attempt_at": t + 20}
    result = {"garments": ["tshirt"], "inpainting": "network", "timings_ms": {"total": 12.5}, "quality": {}}
    old = {"id": job_id, "tenant": "acme", "status": "succeeded", "garment": "tshirt", "stage": "", "progress": "1.0"}
    old |= {"attempts": "1", "cancel_requested": "0", "metadata": '{"sku":"A"}', "webhook_url": "https://x.test/h"}
    old |= {"created_at": str(t), "updated_at": str(t), "started_at": str(t), "finished_at": str(t + 5)}
    old |= {"error": "null", "result": json.dumps(result), "artifacts": json.dumps(artifacts)}
    client.hset(store.job_key(job_id), mapping=old | {"webhook": json.dumps(webhook)})
    record = store.get(job_id)
    assert record.artifacts[1] == ArtifactEntry(name="atlas.png", content_type="image/png", size=9)
    assert record.result.timings_ms == {"total": 12.5} and record.error is None and record.stage is None
    assert record.webhook.state == DeliveryState.pending and record.webhook.attempts[0].status_code == 503
    store.update(job_id, lambda r: {"webhook": r.webhook.model_copy(update={"state": DeliveryState.delivered})})
    written = json.loads(client.hget(store.job_key(job_id), "webhook"))
    assert written == webhook | {"state": "delivered", "redelivered_after": 0}  # the old keys, and the new one
    assert json.loads(client.hget(store.job_key(job_id), "artifacts")) == artifacts
    with pytest.raises(ValueError, match="no field colour"):
        store.update(job_id, lambda r: {"colour": "red"})


def test_structured_fields_round_trip(store):
    record = store.create(store.new_record("acme", "tshirt"))
    store.start_attempt(record.id, 3)
    failed = store.finish(record.id, JobStatus.failed, error={"code": "no-garment", "detail": "none found"})
    assert failed.error == JobError(code="no-garment", detail="none found") and store.get(record.id) == failed


def test_attempts_are_counted_and_capped(store):
    record = store.create(store.new_record("acme", "auto"))
    for attempt in (1, 2, 3):
        started = store.start_attempt(record.id, max_attempts=3)
        assert started.status == JobStatus.running and started.attempts == attempt
    gave_up = store.start_attempt(record.id, max_attempts=3)
    assert gave_up.status == JobStatus.failed and gave_up.error.code == "worker-lost"
    assert "started 3 times" in gave_up.error.detail
    assert store.list("acme", status=JobStatus.failed).items[0].id == record.id
    assert store.list("acme", status=JobStatus.running).items == []


def test_final_states_stick(store):
    record = store.create(store.new_record("acme", "auto"))
    store.start_attempt(record.id, 3)
    assert store.finish(record.id, JobStatus.succeeded, result={"garments": ["tshirt"]}).progress == 1.0
    assert store.finish(record.id, JobStatus.failed).status == JobStatus.succeeded
    assert store.request_cancel(record.id).status == JobStatus.succeeded
    assert store.set_stage(record.id, "texture", 0.5).stage is None
    assert store.start_attempt(record.id, 3).status == JobStatus.succeeded
    with pytest.raises(ValueError, match="not a final status"):
        store.finish(record.id, JobStatus.running)


def test_cancel_requested_before_a_worker_starts(store):
    record = store.create(store.new_record("acme", "auto"))
    store.start_attempt(record.id, 3)
    store.request_cancel(record.id)
    assert store.start_attempt(record.id, 3).status == JobStatus.canceled  # a redelivery honours it


def test_concurrent_updates_lose_nothing(store):
    """Stage updates from a worker racing a cancel from the gateway (WATCH/MULTI)."""
    record = store.create(store.new_record("acme", "auto"))
    store.start_attempt(record.id, 3)

    def stages():
        for k in range(60):
            store.set_stage(record.id, f"s{k}", k / 60)

    thread = threading.Thread(target=stages)
    thread.start()
    store.request_cancel(record.id)
    thread.join()
    after = store.get(record.id)
    assert after.cancel_requested and after.status == JobStatus.running and after.stage == "s59"


def test_retention_expires_records_and_trims_indexes(client):
    store = JobStore(client, prefix=f"test-{uuid.uuid4().hex[:8]}:", retention_s=1)
    record = store.create(store.new_record("acme", "tshirt"))
    assert [r.id for r in store.list("acme").items] == [record.id]
    assert 0 < client.pttl(store.job_key(record.id)) <= 1000
    time.sleep(1.1)
    assert store.get(record.id) is None
    assert store.list("acme").items == [] and store.list(None, garment="tshirt").items == []
    assert client.zcard(f"{store.prefix}idx:t:acme:all") == 0


def test_listing_pages_through_many_jobs(store):
    ids = [store.create(store.new_record("acme", "trousers" if k % 3 else "tshirt")).id for k in range(25)]
    store.create(store.new_record("globex", "tshirt"))
    seen, cursor = [], None
    while True:
        page = store.list("acme", garment="trousers", cursor=cursor, limit=4)
        seen += [r.id for r in page.items]
        if page.next_cursor is None:
            break
        cursor = page.next_cursor
    assert seen == [i for k, i in enumerate(ids) if k % 3][::-1]
    assert len(store.list(None, limit=100).items) == 26


def test_idempotency_claims(client):
    keys = IdempotencyStore(client, prefix=f"test-{uuid.uuid4().hex[:8]}:", ttl_s=24 * 3600)
    first = keys.claim("acme", "k", "fp1", "JOB1")
    assert first.new and first.job_id == "JOB1"
    assert keys.claim("acme", "k", "fp1", "JOB2") == type(first)(job_id="JOB1", new=False, same_request=True)
    assert not keys.claim("acme", "k", "fp2", "JOB3").same_request
    assert keys.claim("globex", "k", "fp1", "JOB4").new
    keys.release("acme", "k")
    assert keys.claim("acme", "k", "fp2", "JOB5").new


def test_ids_of_one_millisecond_keep_their_order():
    ids = [new_id() for _ in range(2000)]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)


def test_a_full_last_page_has_no_cursor(store):
    ids = [store.create(store.new_record("acme", "tshirt")).id for _ in range(4)]
    first = store.list("acme", limit=2)
    assert [r.id for r in first.items] == ids[:1:-1] and first.next_cursor == ids[2]
    last = store.list("acme", limit=2, cursor=first.next_cursor)
    assert [r.id for r in last.items] == ids[1::-1] and last.next_cursor is None
