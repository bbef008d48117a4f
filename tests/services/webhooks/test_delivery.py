"""Delivery attempts against a real endpoint on 127.0.0.1 and a real Valkey: signing, the
retry schedule, 410, redirects, the address guard."""

import json
import uuid

import pytest
import redis

from api_schemas.jobs import ArtifactEntry, JobStatus
from services.settings import Settings
from services.store.jobs import JobStore
from services.webhooks.delivery import Webhooks
from services.webhooks.signing import sign
from tests.support.receiver import Receiver


@pytest.fixture
def receiver():
    with Receiver() as endpoint:
        yield endpoint


@pytest.fixture
def hooks(valkey):
    settings = Settings(
        redis_url=valkey.url(),
        environment="test",
        key_prefix=f"t{uuid.uuid4().hex[:8]}:",
        webhook_allow_networks="127.0.0.0/8",
        webhook_max_attempts=3,
        webhook_retry_base_s=60,
    )
    client = redis.Redis.from_url(valkey.url())
    return Webhooks(settings, client, JobStore(client, settings.key_prefix, 3600))


def ended_job(hooks, url: str, status: JobStatus = JobStatus.failed) -> str:
    jobs = hooks.jobs
    record = jobs.create(jobs.new_record("acme", "tshirt", webhook_url=url, metadata={"sku": "W-1"}))
    jobs.start_attempt(record.id, 3)
    jobs.finish(record.id, status, error={"code": "model-missing", "detail": "no model"})
    assert hooks.schedule(record.id) and not hooks.schedule(record.id)  # planned once
    return record.id


def test_a_signed_event_is_delivered(hooks, receiver):
    job_id = ended_job(hooks, receiver.url())
    assert hooks.deliver(job_id) == "delivered"
    (request,) = receiver.requests
    secret = hooks.secrets.get("acme")
    expected = sign(secret, request.headers["webhook-id"], int(request.headers["webhook-timestamp"]), request.body)
    assert request.headers["webhook-signature"] == expected
    event = json.loads(request.body)
    assert event["type"] == "job.failed" and event["data"]["id"] == job_id
    assert event["data"]["error"]["code"] == "model-missing" and "webhook" not in event["data"]
    webhook = hooks.jobs.get(job_id).webhook
    assert webhook.state == "delivered" and webhook.attempts[0].status_code == 200
    assert hooks.r.zscore(hooks.due_key, job_id) is None
    assert hooks.deliver(job_id) == "delivered" and len(receiver.requests) == 1  # a duplicate task does nothing


def test_failures_are_retried_with_backoff_then_given_up(hooks, receiver):
    receiver.answers.extend([(500, {}), (302, {"location": "http://127.0.0.1:1/elsewhere"}), (503, {})])
    job_id = ended_job(hooks, receiver.url())
    assert hooks.deliver(job_id) == "pending"
    due = hooks.r.zscore(hooks.due_key, job_id)
    record = hooks.jobs.get(job_id).webhook
    assert 29_000 <= record.next_attempt_at - record.attempts[0].at <= 61_000  # 60 s, jittered
    assert due == record.next_attempt_at and hooks.claim_due() == []  # not due yet
    assert hooks.deliver(job_id) == "pending"
    assert hooks.deliver(job_id) == "failed"
    attempts = hooks.jobs.get(job_id).webhook.attempts
    assert [a.status_code for a in attempts] == [500, 302, 503]
    assert "redirects are not followed" in attempts[1].error
    assert [r.path for r in receiver.requests] == ["/hook"] * 3  # the redirect was not followed
    assert len({r.headers["webhook-id"] for r in receiver.requests}) == 1  # the same message each time


def test_due_retries_are_claimed_once(hooks, receiver):
    job_id = ended_job(hooks, receiver.url())
    hooks.r.zadd(hooks.due_key, {job_id: 0})
    assert hooks.claim_due() == [job_id] and hooks.claim_due() == []


def test_410_disables_the_endpoint(hooks, receiver):
    receiver.answers.append((410, {}))
    assert hooks.deliver(ended_job(hooks, receiver.url())) == "disabled"
    later = ended_job(hooks, receiver.url(), JobStatus.succeeded)
    assert hooks.deliver(later) == "disabled" and len(receiver.requests) == 1


def test_a_private_address_is_never_called(hooks, receiver):
    hooks.allowed = []
    job_id = ended_job(hooks, receiver.url())
    assert hooks.deliver(job_id) == "failed" and receiver.requests == []
    assert "not a public address" in hooks.jobs.get(job_id).webhook.attempts[0].error


def test_an_unreachable_endpoint_is_retried(hooks):
    job_id = ended_job(hooks, "http://127.0.0.1:1/hook")
    assert hooks.deliver(job_id) == "pending"
    attempt = hooks.jobs.get(job_id).webhook.attempts[0]
    assert attempt.status_code is None and "ConnectError" in attempt.error


def test_no_url_or_a_running_job_plans_nothing_and_a_canceled_one_its_event(hooks, receiver):
    jobs = hooks.jobs
    plain = jobs.create(jobs.new_record("acme", "auto"))
    jobs.finish(plain.id, JobStatus.failed)
    running = jobs.create(jobs.new_record("acme", "auto", webhook_url=receiver.url()))
    jobs.start_attempt(running.id, 3)
    assert not hooks.schedule(plain.id) and not hooks.schedule(running.id)
    canceled = jobs.create(jobs.new_record("acme", "auto", webhook_url=receiver.url()))
    jobs.request_cancel(canceled.id)
    assert hooks.schedule(canceled.id) and hooks.deliver(canceled.id) == "delivered"
    assert json.loads(receiver.requests[-1].body)["type"] == "job.canceled"


class Hostile:
    """A raw TCP endpoint on 127.0.0.1 that answers every connection with ``script``: a list
    of ``(bytes, seconds to wait after)`` (a trickle, or headers and then a huge body)."""

    def __init__(self, script: list[tuple[bytes, float]]) -> None:
        import socket
        import threading

        self.script = script
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.closed = threading.Event()
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        import threading
        import time

        while not self.closed.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return

            def answer(conn=conn) -> None:
                with conn:
                    conn.settimeout(5)
                    try:
                        conn.recv(65536)
                        for data, pause in self.script:
                            conn.sendall(data)
                            time.sleep(pause)
                    except OSError:  # the client hung up: what the deadline is for
                        pass

            threading.Thread(target=answer, daemon=True).start()

    def url(self) -> str:
        return f"http://127.0.0.1:{self.sock.getsockname()[1]}/hook"

    def close(self) -> None:
        self.closed.set()
        self.sock.close()


@pytest.fixture
def fast_hooks(hooks):
    hooks.settings = hooks.settings.model_copy(update={"webhook_deadline_s": 1.5, "webhook_timeout_s": 1.0})
    return hooks


def test_a_receiver_that_trickles_its_answer_is_cut_off_at_the_deadline_and_recorded(fast_hooks):
    """A byte every 0.4 s (each read within the read timeout, the answer never complete): the
    attempt ends at the wall-clock deadline, is recorded, and is retried later."""
    import time

    trickle = Hostile([(b"HTTP/1.1 200 OK\r\n", 0.4)] + [(b"X", 0.4)] * 40)
    try:
        job_id = ended_job(fast_hooks, trickle.url())
        started = time.perf_counter()
        assert fast_hooks.deliver(job_id) == "pending"
        assert time.perf_counter() - started < 3.0
        (attempt,) = fast_hooks.jobs.get(job_id).webhook.attempts
        assert attempt.status_code is None and "deadline" in attempt.error and attempt.duration_ms < 3000
    finally:
        trickle.close()


def test_a_huge_answer_is_not_read(fast_hooks):
    """200 and then a body announced as 400 MB, sent slowly: delivered from the status line,
    without waiting for or holding the body."""
    import time

    headers = b"HTTP/1.1 200 OK\r\ncontent-length: 400000000\r\n\r\n"
    big = Hostile([(headers, 0.0)] + [(b"x" * 65536, 0.2)] * 50)
    try:
        job_id = ended_job(fast_hooks, big.url())
        started = time.perf_counter()
        assert fast_hooks.deliver(job_id) == "delivered"
        assert time.perf_counter() - started < 1.0
    finally:
        big.close()


def test_a_batch_sends_batch_completed_with_its_counts_once_its_last_job_ends(hooks, receiver):
    jobs, batches = hooks.jobs, hooks.batches
    batch_id = batches.new_id()
    records = [jobs.create(jobs.new_record("acme", "auto", batch_id=batch_id)) for _ in range(2)]
    items = [{"sku": f"S{i}", "job_id": r.id, "error": None} for i, r in enumerate(records)]
    batches.create("acme", [*items, {"sku": "BAD", "job_id": None, "error": "refused"}], receiver.url(), batch_id)
    jobs.finish(records[0].id, JobStatus.succeeded)
    assert hooks.batch_progressed(batch_id) is None  # one job to go
    jobs.finish(records[1].id, JobStatus.failed, error={"code": "image-unreachable", "detail": "gone"})
    subject = hooks.batch_progressed(batch_id)
    assert subject == f"batch:{batch_id}" and hooks.batch_progressed(batch_id) is None  # planned once
    assert hooks.deliver(subject) == "delivered" and hooks.deliver(subject) == "delivered"
    (request,) = receiver.requests
    secret = hooks.secrets.get("acme")
    expected = sign(secret, request.headers["webhook-id"], int(request.headers["webhook-timestamp"]), request.body)
    assert request.headers["webhook-signature"] == expected
    event = json.loads(request.body)
    assert event["type"] == "batch.completed" and event["data"]["id"] == batch_id
    assert event["data"]["counts"] == {"succeeded": 1, "failed": 1, "rejected": 1} and event["data"]["done"]
    assert "items" not in event["data"] and event["data"]["completed_at"]
    assert batches.get(batch_id).webhook.state == "delivered" and hooks.r.zscore(hooks.due_key, subject) is None


def test_a_batch_event_that_fails_is_retried_like_a_jobs(hooks, receiver):
    jobs, batches = hooks.jobs, hooks.batches
    batch_id = batches.new_id()
    record = jobs.create(jobs.new_record("acme", "auto", batch_id=batch_id))
    batches.create("acme", [{"sku": "A", "job_id": record.id, "error": None}], receiver.url(), batch_id)
    jobs.finish(record.id, JobStatus.succeeded)
    subject = hooks.batch_progressed(batch_id)
    receiver.answers.append((503, {}))
    assert hooks.deliver(subject) == "pending"
    webhook = batches.get(batch_id).webhook
    assert webhook.attempts[0].status_code == 503 and hooks.r.zscore(hooks.due_key, subject) == webhook.next_attempt_at


def test_payload_hrefs_are_absolute_under_the_public_url(hooks, receiver):
    settings = hooks.settings.model_copy(update={"public_url": "https://api.example.com"})
    absolute = Webhooks(settings, hooks.r, hooks.jobs)
    jobs = hooks.jobs
    entry = ArtifactEntry(name="atlas.png", content_type="image/png", size=3)
    record = jobs.create(jobs.new_record("acme", "tshirt", webhook_url=receiver.url(), artifacts=[entry]))
    jobs.start_attempt(record.id, 3)
    jobs.finish(record.id, JobStatus.succeeded)
    assert absolute.schedule(record.id) and absolute.deliver(record.id) == "delivered"
    (artifact,) = json.loads(receiver.requests[0].body)["data"]["artifacts"]
    assert artifact["href"] == f"https://api.example.com/v1/jobs/{record.id}/artifacts/atlas.png"


def test_a_redelivery_sends_the_event_again_with_fresh_retries_and_re_enables_a_410(hooks, receiver):
    job_id = ended_job(hooks, receiver.url())
    assert hooks.deliver(job_id) == "delivered"
    assert hooks.redeliver(job_id) and hooks.jobs.get(job_id).webhook.state == "pending"
    assert hooks.deliver(job_id) == "delivered" and len(receiver.requests) == 2
    webhook = hooks.jobs.get(job_id).webhook
    assert len(webhook.attempts) == 2 and webhook.redelivered_after == 1
    receiver.answers.append((410, {}))
    assert hooks.redeliver(job_id) and hooks.deliver(job_id) == "disabled"
    assert hooks.redeliver(job_id)  # the operator asks again: the URL is enabled again
    assert not hooks.r.sismember(hooks.disabled_key("acme"), receiver.url())
    receiver.answers.extend([(503, {}), (503, {})])
    assert hooks.deliver(job_id) == "pending" and hooks.deliver(job_id) == "pending"  # 3 attempts allowed anew
    assert hooks.deliver(job_id) == "delivered"
    queued = hooks.jobs.create(hooks.jobs.new_record("acme", "tshirt", webhook_url=receiver.url()))
    assert not hooks.redeliver(queued.id)  # not ended: no event yet
