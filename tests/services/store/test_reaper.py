"""The reaper against a real Valkey: running jobs that no live heartbeat lists are requeued,
canceled or failed; the others are left alone."""

import json
import uuid
from datetime import UTC, datetime

import pytest
import redis

from api_schemas.admin import ActiveTask, WorkerStatus
from api_schemas.jobs import JobStatus
from services.store.jobs import JobStore
from services.store.reaper import reap, reap_phantoms
from services.store.workers import WorkerRegistry
from workers.queues import BATCH_PRIORITY, PRIORITY_STEPS, queue_lists


@pytest.fixture
def stores(valkey):
    client = redis.Redis.from_url(valkey.url())
    prefix = f"reap-{uuid.uuid4().hex[:8]}:"
    return JobStore(client, prefix, 3600), WorkerRegistry(client, prefix)


def running(jobs: JobStore, attempts: int = 1, cancel: bool = False) -> str:
    record = jobs.create(jobs.new_record("acme", "tshirt"))
    for _ in range(attempts):
        jobs.start_attempt(record.id, 5)
    if cancel:
        jobs.request_cancel(record.id)
    return record.id


def beat(registry: WorkerRegistry, *job_ids: str) -> None:
    now = datetime.now(UTC)
    registry.beat(
        WorkerStatus(
            name="w1@host",
            pid=1,
            queues=["digitize"],
            concurrency=1,
            started_at=now,
            seen_at=now,
            active=[ActiveTask(task="digitize.run", job_id=j) for j in job_ids],
        )
    )


def test_orphans_are_requeued_canceled_or_failed_and_live_jobs_kept(stores):
    jobs, registry = stores
    alive, orphan, canceled, spent = running(jobs), running(jobs), running(jobs, cancel=True), running(jobs, 3)
    beat(registry, alive)
    reaped = {r.job_id: r.status for r in reap(jobs, registry, max_attempts=3, grace_ms=0)}
    assert reaped == {orphan: JobStatus.queued, canceled: JobStatus.canceled, spent: JobStatus.failed}
    assert jobs.get(alive).status == JobStatus.running
    assert jobs.get(orphan).status == JobStatus.queued and jobs.get(orphan).attempts == 1
    assert jobs.get(spent).error.code == "worker-lost"
    assert reap(jobs, registry, max_attempts=3, grace_ms=0) == []  # nothing twice


def test_a_job_that_has_just_started_is_given_time_to_show_in_a_heartbeat(stores):
    jobs, registry = stores
    fresh = running(jobs)
    assert reap(jobs, registry, max_attempts=3, grace_ms=60_000) == []
    assert jobs.get(fresh).status == JobStatus.running


def test_a_queued_record_whose_task_never_reached_the_queue_fails_and_one_that_did_is_kept(stores):
    """Records written by a gateway whose enqueue failed (``dispatched`` False): failed as
    ``queue-unavailable`` past the grace, unless a message of the queue names them (the mark was
    lost, not the task); records from before the field (None) and dispatched ones are kept."""
    jobs, _ = stores
    broker, queue = jobs.r, f"{jobs.prefix}digitize-test"
    phantom = jobs.create(jobs.new_record("acme", "tshirt", dispatched=False)).id
    queued_unmarked = jobs.create(jobs.new_record("acme", "tshirt", dispatched=False)).id
    legacy = jobs.create(jobs.new_record("acme", "tshirt")).id
    batch_unmarked = jobs.create(jobs.new_record("acme", "tshirt", dispatched=False)).id
    sent = jobs.create(jobs.new_record("acme", "tshirt", dispatched=False)).id
    jobs.mark_dispatched(sent)
    broker.rpush(queue, json.dumps({"body": "x", "headers": {"argsrepr": repr([queued_unmarked])}}))
    # a batch job's message waits in the queue's lower-priority list
    batch_list = queue_lists(queue)[PRIORITY_STEPS.index(BATCH_PRIORITY)]
    broker.rpush(batch_list, json.dumps({"body": "x", "headers": {"argsrepr": repr([batch_unmarked])}}))
    assert reap_phantoms(jobs, broker, queue, grace_ms=60_000) == []  # all too young
    reaped = reap_phantoms(jobs, broker, queue, grace_ms=-1000)
    assert [(r.job_id, r.status) for r in reaped] == [(phantom, JobStatus.failed)]
    assert jobs.get(phantom).error.code == "queue-unavailable"
    assert jobs.get(queued_unmarked).dispatched is True and jobs.get(queued_unmarked).status == JobStatus.queued
    assert jobs.get(batch_unmarked).dispatched is True
    assert jobs.get(legacy).status == jobs.get(sent).status == JobStatus.queued
