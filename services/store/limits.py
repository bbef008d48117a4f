"""Per-tenant fairness at intake: a rate limit on job submissions and a cap on queued jobs.

The rate limit is a fixed window of ``window_s`` seconds per tenant (an ``INCR`` on a key that
expires with its window): simple, shared by every gateway, and at most twice the quota across a
window boundary. The cap counts the tenant's queued jobs from the job store's status index, so
one tenant cannot fill the queue for everyone. Answers carry the IETF ``RateLimit-Policy`` and
``RateLimit`` fields (draft-ietf-httpapi-ratelimit-headers) with the quota left.
"""

import time
from dataclasses import dataclass

import redis

from api_schemas.jobs import JobStatus
from services.store.jobs import JobStore

POLICY = "jobs"


@dataclass(frozen=True)
class Verdict:
    allowed: bool
    remaining: int  # submissions left in this window
    reset_s: int  # seconds until the window ends
    queued: int  # the tenant's queued jobs before this one
    reason: str | None = None  # "rate" or "queue" when refused

    def headers(self, quota: int, window_s: int) -> dict[str, str]:
        return {
            "RateLimit-Policy": f'"{POLICY}";q={quota};w={window_s}',
            "RateLimit": f'"{POLICY}";r={self.remaining};t={self.reset_s}',
        }


class TenantLimits:
    def __init__(self, client: redis.Redis, jobs: JobStore, prefix: str, quota: int, window_s: int, max_queued: int):
        self.r, self.jobs, self.prefix = client, jobs, prefix
        self.quota, self.window_s, self.max_queued = quota, window_s, max_queued

    def admit(self, tenant: str, jobs: int = 1) -> Verdict:
        """Count one submission of ``tenant`` (of ``jobs`` jobs: a batch is one submission) and
        say whether it may go on: its queued jobs and these must stay within the cap."""
        now = time.time()
        window = int(now // self.window_s)
        reset = max(1, int((window + 1) * self.window_s - now + 0.999))
        key = f"{self.prefix}ratelimit:{tenant}:{window}"
        with self.r.pipeline(transaction=True) as pipe:
            pipe.incr(key)
            pipe.expire(key, self.window_s + 1)
            pipe.zcard(self.jobs.status_index(JobStatus.queued, tenant))
            count, _, queued = pipe.execute()
        remaining = max(0, self.quota - int(count))
        if int(count) > self.quota:
            return Verdict(False, 0, reset, int(queued), "rate")
        if int(queued) + jobs > self.max_queued:
            return Verdict(False, remaining, reset, int(queued), "queue")
        return Verdict(True, remaining, reset, int(queued))
