"""Delivery of a job's event (``job.succeeded`` / ``job.failed``) to its ``webhook_url``.

The schedule is data, not Celery countdowns: the sorted set ``<prefix>webhooks:due`` scores
each job id by the time its next attempt is due, and the scheduler (``webhooks.scan``, run by
Celery beat; one beat per deployment) queues the due ones. Every attempt is appended to the
job record. Redirects are not followed; a 410 disables the URL for the tenant. Each attempt
checks the URL's addresses and connects to one of those (``pinning``), never to a second DNS
answer, reads the status line and headers only, and ends by ``webhook_deadline_s`` whatever the
receiver does, so that it is always recorded (well inside the task's time limits).
"""

import json
import logging
import random
import ssl
import time
from datetime import UTC, datetime

import httpx
import redis

from api_schemas.jobs import DeliveryState, JobStatus, WebhookEvent
from services.settings import Settings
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

    def claim_due(self, limit: int = 100) -> list[str]:
        """The job ids whose next attempt is due, leased so the next scan skips them."""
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

    def deliver(self, job_id: str) -> DeliveryState | None:
        """One attempt; returns the delivery state after it (None if the job is gone)."""
        record = self.jobs.get(job_id)
        webhook = record.webhook if record is not None else None
        if record is None or not record.webhook_url or webhook is None or webhook.state != DeliveryState.pending:
            self.r.zrem(self.due_key, job_id)
            return webhook.state if webhook is not None else None
        url, event = record.webhook_url, webhook.event
        if self.r.sismember(self.disabled_key(record.tenant), url):
            return self._record(
                job_id, None, "the endpoint answered 410 Gone earlier; not called", DeliveryState.disabled
            )
        started = time.perf_counter()
        status_code, error, permanent = None, None, False
        try:
            addresses = check_target(url, self.allowed, self.resolve)
            data = public(record).model_dump(mode="json", exclude={"webhook"})
            body = json.dumps({"type": event, "timestamp": datetime.now(UTC).isoformat(), "data": data}).encode()
            signing = self.secrets.secrets(record.tenant).signing
            signed = headers(signing, f"msg_{job_id}_{event}", int(time.time()), body)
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
        attempts = len(webhook.attempts) + 1
        if status_code is not None and 200 <= status_code < 300:
            state = DeliveryState.delivered
        elif status_code == 410:
            self.r.sadd(self.disabled_key(record.tenant), url)
            state, error = DeliveryState.disabled, "the endpoint answered 410 Gone; it gets no more events"
        else:
            if status_code is not None:
                error = f"the endpoint answered {status_code}" + (
                    " (redirects are not followed)" if 300 <= status_code < 400 else ""
                )
            gave_up = permanent or attempts >= self.settings.webhook_max_attempts
            state = DeliveryState.failed if gave_up else DeliveryState.pending
        return self._record(job_id, status_code, error, state, duration, attempts)

    def _record(
        self,
        job_id: str,
        status_code: int | None,
        error: str | None,
        state: DeliveryState,
        duration_ms: float = 0.0,
        attempts: int = 0,
    ) -> DeliveryState:
        """Append the attempt to the job, and plan the next one if the state stays pending."""
        next_at = now_ms() + int(1000 * self.backoff_s(attempts)) if state == DeliveryState.pending else None
        attempt = WebhookAttemptEntry(
            at=now_ms(), status_code=status_code, error=error, duration_ms=round(duration_ms, 1)
        )

        def change(record: JobRecord) -> dict[str, WebhookState] | None:
            if record.webhook is None:  # planned before this attempt; never removed
                return None
            update = {"attempts": [*record.webhook.attempts, attempt], "state": state, "next_attempt_at": next_at}
            return {"webhook": record.webhook.model_copy(update=update)}

        self.jobs.update(job_id, change)
        self.metrics.count_webhook_attempt(state)
        if next_at is None:
            self.r.zrem(self.due_key, job_id)
        else:
            self.r.zadd(self.due_key, {job_id: next_at})
        log.info("webhook of job %s: %s (%s)", job_id, state, error or status_code)
        return state

    def backoff_s(self, attempts: int) -> float:
        """Exponential, capped, with jitter (between half and all of the step)."""
        step = min(self.settings.webhook_retry_base_s * 2 ** max(attempts - 1, 0), self.settings.webhook_retry_max_s)
        return step * random.uniform(0.5, 1.0)
