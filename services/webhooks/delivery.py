"""Delivery of a job's event (``job.succeeded`` / ``job.failed`` / ``job.canceled``) and of a
batch's ``batch.completed`` to their ``webhook_url``.

The schedule is data, not Celery countdowns: the sorted set ``<prefix>webhooks:due`` scores
each subject (a job id, or ``batch:<id>``) by the time its next attempt is due, and the
scheduler (``webhooks.scan``, run by Celery beat; one beat per deployment) queues the due ones.
Every attempt is appended to the job's or the batch's record. Redirects are not followed; a
410 disables the URL for the tenant. Each attempt checks the URL's addresses and connects to
one of those (``pinning``), never to a second DNS answer, reads the status line and headers
only, and ends by ``webhook_deadline_s`` whatever the receiver does, so that it is always
recorded (well inside the task's time limits).
"""

import json
import logging
import random
import ssl
import time
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

import httpx
import redis

from api_schemas.jobs import DeliveryState, JobStatus, WebhookEvent
from services.settings import Settings
from services.store.batches import Batch, BatchStore
from services.store.jobs import JobRecord, JobStore, WebhookAttemptEntry, WebhookState, now_ms
from services.store.metrics import MetricsStore
from services.store.public import public
from services.webhooks.addresses import (
    BlockedTarget,
    Resolver,
    UnresolvedTarget,
    check_target,
    parse_networks,
    system_resolver,
)
from services.webhooks.pinning import DeadlineExceeded, pinned_client, status_within
from services.webhooks.secrets import SecretStore
from services.webhooks.signing import headers

log = logging.getLogger(__name__)
LEASE_MS = 120_000  # a queued delivery is not queued again for this long (> any timeout)
BATCH_SUBJECT = "batch:"
EVENTS = {
    JobStatus.succeeded: WebhookEvent.succeeded,
    JobStatus.failed: WebhookEvent.failed,
    JobStatus.canceled: WebhookEvent.canceled,
}


class Webhooks:
    """Plans, schedules and delivers the jobs' events. ``resolve`` is the SSRF guard's resolver
    and ``verify`` the TLS trust of the receivers (default: certifi's roots)."""

    def __init__(
        self,
        settings: Settings,
        client: redis.Redis,
        jobs: JobStore,
        resolve: Resolver = system_resolver,
        verify: ssl.SSLContext | bool = True,
    ) -> None:
        self.settings = settings
        self.r = client
        self.jobs = jobs
        self.batches = BatchStore(client, jobs, settings.key_prefix, settings.job_retention_s)
        self.secrets = SecretStore(client, settings.key_prefix)
        self.metrics = MetricsStore(client, settings.key_prefix)
        self.due_key = f"{settings.key_prefix}webhooks:due"
        self.allowed = parse_networks(settings.webhook_allow_networks)
        self.resolve = resolve
        self.verify = verify

    def disabled_key(self, tenant: str) -> str:
        return f"{self.settings.key_prefix}webhooks:disabled:{tenant}"

    def schedule(self, job_id: str) -> bool:
        """Plan the event of a job that has just ended. True when this call planned it: the
        caller then queues the first attempt at once."""
        planned = []

        def change(record: JobRecord) -> dict[str, WebhookState] | None:
            if not record.webhook_url or record.webhook is not None or record.status not in EVENTS:
                return None
            planned.append(True)
            return {"webhook": WebhookState(event=EVENTS[record.status], next_attempt_at=now_ms())}

        self.jobs.update(job_id, change)
        if planned:
            self.r.zadd(self.due_key, {job_id: now_ms() + LEASE_MS})
        return bool(planned)

    def redeliver(self, job_id: str) -> bool:
        """Deliver an ended job's event again, whatever became of it (delivered, given up, or
        its URL disabled by a 410, which this re-enables): its state goes back to pending and
        the next attempt joins the log. False when there is no event to send."""
        record = self.jobs.get(job_id)
        if record is None or not record.webhook_url or record.status not in EVENTS:
            return False
        if record.webhook is not None and record.webhook.state == DeliveryState.pending:
            return True  # already on its way
        self.enable(record.tenant, record.webhook_url)
        planned = []

        def change(current: JobRecord) -> dict[str, WebhookState] | None:
            if not current.webhook_url or current.status not in EVENTS:
                return None
            planned.append(True)
            earlier = current.webhook.attempts if current.webhook else []
            state = WebhookState(
                event=EVENTS[current.status],
                attempts=earlier,
                next_attempt_at=now_ms(),
                redelivered_after=len(earlier),
            )
            return {"webhook": state}

        self.jobs.update(job_id, change)
        if planned:
            self.r.zadd(self.due_key, {job_id: now_ms() + LEASE_MS})
        return bool(planned)

    def claim_due(self, limit: int = 100) -> list[str]:
        """The subjects whose next attempt is due, leased so the next scan skips them."""
        now = now_ms()
        members = self.r.zrangebyscore(self.due_key, "-inf", now, start=0, num=limit)
        # bytes, every one: no withscores, and the client does not decode replies
        ids = [m.decode() for m in members if isinstance(m, bytes)]
        if ids:
            self.r.zadd(self.due_key, {job_id: now + LEASE_MS for job_id in ids}, xx=True)
        return ids

    def send_test(self, tenant: str, url: str) -> tuple[int | None, str | None, float]:
        """Send one signed ``webhook.test`` event to ``url`` now, through the same guard and
        deadline as events; ``(status code, error, milliseconds)``. Nothing is recorded."""
        started = time.perf_counter()
        status_code, error = None, None
        try:
            addresses = check_target(url, self.allowed, self.resolve)
            payload = {"type": "webhook.test", "timestamp": datetime.now(UTC).isoformat(), "data": {"tenant": tenant}}
            body = json.dumps(payload).encode()
            msg_id = f"msg_test_{int(time.time() * 1000)}"
            signed = headers(self.secrets.secrets(tenant).signing, msg_id, int(time.time()), body)
            deadline = self.settings.webhook_deadline_s
            with pinned_client(min(self.settings.webhook_timeout_s, deadline), self.verify) as http:
                status_code = status_within(deadline, http, url, addresses, body, signed)
        except (BlockedTarget, UnresolvedTarget, httpx.HTTPError, DeadlineExceeded) as exc:
            error = f"{type(exc).__name__}: {exc}"
        if status_code is not None and not 200 <= status_code < 300:
            error = f"the endpoint answered {status_code}"
        return status_code, error, (time.perf_counter() - started) * 1e3

    def enable(self, tenant: str, url: str) -> bool:
        """Let a URL that answered 410 get events again; whether it was disabled."""
        return bool(self.r.srem(self.disabled_key(tenant), url))

    def batch_progressed(self, batch_id: str) -> str | None:
        """Complete the batch if its last job has just ended, and plan its ``batch.completed``
        event; the subject for the caller to queue at once when this call planned it."""
        batch = self.batches.complete(batch_id)
        if batch is None or not batch.webhook_url:
            return None
        planned = []

        def change(current: Batch) -> WebhookState | None:
            if current.webhook is not None:
                return None
            planned.append(True)
            return WebhookState(event=WebhookEvent.batch_completed, next_attempt_at=now_ms())

        self.batches.update_webhook(batch_id, change)
        if not planned:
            return None
        subject = BATCH_SUBJECT + batch_id
        self.r.zadd(self.due_key, {subject: now_ms() + LEASE_MS})
        return subject

    def deliver(self, subject: str) -> DeliveryState | None:
        """One attempt of a subject's event: a job id, or ``batch:<id>``; returns the delivery
        state after it (None if the job or batch is gone)."""
        if subject.startswith(BATCH_SUBJECT):
            return self._deliver_batch(subject)
        record = self.jobs.get(subject)
        webhook = record.webhook if record is not None else None
        if record is None or not record.webhook_url or webhook is None or webhook.state != DeliveryState.pending:
            self.r.zrem(self.due_key, subject)
            return webhook.state if webhook is not None else None

        def data() -> dict[str, Any]:
            return public(record, self.settings.public_url).model_dump(mode="json", exclude={"webhook"})

        def append(entry: WebhookAttemptEntry, state: DeliveryState, next_at: int | None) -> None:
            def change(current: JobRecord) -> dict[str, WebhookState] | None:
                if current.webhook is None:  # planned before this attempt; never removed
                    return None
                update = {"attempts": [*current.webhook.attempts, entry], "state": state, "next_attempt_at": next_at}
                return {"webhook": current.webhook.model_copy(update=update)}

            self.jobs.update(subject, change)

        return self._attempt(subject, record.tenant, record.webhook_url, webhook, data, append)

    def _deliver_batch(self, subject: str) -> DeliveryState | None:
        batch_id = subject.removeprefix(BATCH_SUBJECT)
        batch = self.batches.get(batch_id)
        webhook = batch.webhook if batch is not None else None
        if batch is None or not batch.webhook_url or webhook is None or webhook.state != DeliveryState.pending:
            self.r.zrem(self.due_key, subject)
            return webhook.state if webhook is not None else None

        def data() -> dict[str, Any]:
            return self.batches.public(batch, limit=0).model_dump(mode="json", exclude={"webhook", "items"})

        def append(entry: WebhookAttemptEntry, state: DeliveryState, next_at: int | None) -> None:
            def change(current: Batch) -> WebhookState | None:
                if current.webhook is None:
                    return None
                update = {"attempts": [*current.webhook.attempts, entry], "state": state, "next_attempt_at": next_at}
                return current.webhook.model_copy(update=update)

            self.batches.update_webhook(batch_id, change)

        return self._attempt(subject, batch.tenant, batch.webhook_url, webhook, data, append)

    def _attempt(
        self,
        subject: str,
        tenant: str,
        url: str,
        webhook: WebhookState,
        data: Callable[[], dict[str, Any]],
        append: Callable[[WebhookAttemptEntry, DeliveryState, int | None], None],
    ) -> DeliveryState:
        """Send the signed event with ``data()`` to ``url`` and record the attempt (``append``)."""
        if self.r.sismember(self.disabled_key(tenant), url):
            gone = "the endpoint answered 410 Gone earlier; not called"
            return self._record(subject, append, None, gone, DeliveryState.disabled)
        event = webhook.event
        started = time.perf_counter()
        status_code: int | None = None
        error: str | None = None
        permanent = False
        try:
            addresses = check_target(url, self.allowed, self.resolve)
            body = json.dumps({"type": event, "timestamp": datetime.now(UTC).isoformat(), "data": data()}).encode()
            signing = self.secrets.secrets(tenant).signing
            signed = headers(signing, f"msg_{subject.replace(':', '_')}_{event}", int(time.time()), body)
            # A client per attempt: the deadline closes it under a receiver that does not answer.
            with pinned_client(
                min(self.settings.webhook_timeout_s, self.settings.webhook_deadline_s), self.verify
            ) as http:
                status_code = status_within(self.settings.webhook_deadline_s, http, url, addresses, body, signed)
        except BlockedTarget as exc:
            error, permanent = str(exc), True
        except (UnresolvedTarget, httpx.HTTPError, DeadlineExceeded) as exc:
            error = f"{type(exc).__name__}: {exc}"
        duration = (time.perf_counter() - started) * 1e3
        attempts = len(webhook.attempts) - webhook.redelivered_after + 1
        if status_code is not None and 200 <= status_code < 300:
            state = DeliveryState.delivered
        elif status_code == 410:
            self.r.sadd(self.disabled_key(tenant), url)
            state, error = DeliveryState.disabled, "the endpoint answered 410 Gone; it gets no more events"
        else:
            if status_code is not None:
                error = f"the endpoint answered {status_code}" + (
                    " (redirects are not followed)" if 300 <= status_code < 400 else ""
                )
            gave_up = permanent or attempts >= self.settings.webhook_max_attempts
            state = DeliveryState.failed if gave_up else DeliveryState.pending
        return self._record(subject, append, status_code, error, state, duration, attempts)

    def _record(
        self,
        subject: str,
        append: Callable[[WebhookAttemptEntry, DeliveryState, int | None], None],
        status_code: int | None,
        error: str | None,
        state: DeliveryState,
        duration_ms: float = 0.0,
        attempts: int = 0,
    ) -> DeliveryState:
        """Append the attempt, and plan the next one if the state stays pending."""
        next_at = now_ms() + int(1000 * self.backoff_s(attempts)) if state == DeliveryState.pending else None
        attempt = WebhookAttemptEntry(
            at=now_ms(), status_code=status_code, error=error, duration_ms=round(duration_ms, 1)
        )
        append(attempt, state, next_at)
        self.metrics.count_webhook_attempt(state)
        if next_at is None:
            self.r.zrem(self.due_key, subject)
        else:
            self.r.zadd(self.due_key, {subject: next_at})
        log.info("webhook of %s: %s (%s)", subject, state, error or status_code)
        return state

    def backoff_s(self, attempts: int) -> float:
        """Exponential, capped, with jitter (between half and all of the step)."""
        step = min(self.settings.webhook_retry_base_s * 2 ** max(attempts - 1, 0), self.settings.webhook_retry_max_s)
        return step * random.uniform(0.5, 1.0)
