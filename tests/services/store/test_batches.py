"""The batch store against a real Valkey server: progress from the jobs' records, completion
once, the event's delivery state."""

import uuid

import pytest
import redis

from api_schemas.jobs import JobStatus, WebhookEvent
from services.store.batches import BatchStore
from services.store.jobs import JobStore, WebhookState


@pytest.fixture
def stores(valkey):
    client = redis.Redis.from_url(valkey.url())
    prefix = f"test-{uuid.uuid4().hex[:8]}:"
    jobs = JobStore(client, prefix=prefix, retention_s=3600)
    return jobs, BatchStore(client, jobs, prefix, 3600)


def _batch(jobs, batches, n: int = 2):
    batch_id = batches.new_id()
    records = [jobs.create(jobs.new_record("acme", "auto", batch_id=batch_id)) for _ in range(n)]
    items = [{"sku": f"S{i}", "job_id": r.id, "error": None} for i, r in enumerate(records)]
    items.append({"sku": "BAD", "job_id": None, "error": "image_url: refused"})
    return batches.create("acme", items, "https://hooks.example/b", batch_id), records


def test_a_batch_completes_once_when_its_last_job_ends(stores):
    jobs, batches = stores
    batch, (first, second) = _batch(jobs, batches)
    assert jobs.get(first.id).batch_id == batch.id
    view = batches.public(batch)
    assert view.counts == {"queued": 2, "rejected": 1} and view.progress == pytest.approx(1 / 3) and not view.done
    jobs.finish(first.id, JobStatus.failed, error={"code": "x", "detail": "y"})
    assert batches.complete(batch.id) is None  # one job still queued
    jobs.request_cancel(second.id)
    done = batches.complete(batch.id)
    assert done is not None and done.completed_at_ms is not None
    assert batches.complete(batch.id) is None  # only the first caller completes it
    view = batches.public(batches.get(batch.id), limit=0)
    assert view.done and view.completed_at is not None and view.items == [] and view.next_cursor is None
    assert view.counts == {"failed": 1, "canceled": 1, "rejected": 1}


def test_the_delivery_state_is_changed_atomically(stores):
    jobs, batches = stores
    batch, _ = _batch(jobs, batches, 1)
    state = WebhookState(event=WebhookEvent.batch_completed, next_attempt_at=1)
    assert batches.update_webhook(batch.id, lambda b: state if b.webhook is None else None) == state
    assert batches.update_webhook(batch.id, lambda b: state if b.webhook is None else None) == state  # unchanged
    assert batches.get(batch.id).webhook == state and batches.public(batches.get(batch.id)).webhook.event == state.event
    assert batches.update_webhook(batches.new_id(), lambda b: state) is None  # no such batch
