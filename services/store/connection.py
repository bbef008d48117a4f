"""The Redis clients of the job store: both wait out a restart, for as long as their role allows.

A command that finds the server gone raises at once (a refused connection costs nothing), so
the retry policy decides what an outage looks like:

- the gateway retries a refused or lost connection for about ``GD_GATEWAY_STORE_WAIT_S`` (5 s),
  so that a restart of the server (about a second under ``make run``) costs a request some
  latency, not a 503; past that it lets the error through, which the app answers as a 503
  with ``Retry-After``. A timeout (a frozen server) is not retried: the command may have been
  sent, and a write sent twice could land twice;
- a worker (``patient``) retries for about ``GD_WORKER_STORE_WAIT_S``, timeouts too, so that a
  job running across a restart of Redis carries on at its next stage instead of failing or
  being stranded (the task's own retry would need the broker, which is often the same server).
"""

import redis
from redis.backoff import ExponentialBackoff
from redis.retry import Retry

from services.settings import Settings

BACKOFF_BASE_S = 0.05
BACKOFF_CAP_S = 1.0


def retries_within(seconds: float, base: float = BACKOFF_BASE_S, cap: float = BACKOFF_CAP_S) -> int:
    """How many retries fill ``seconds`` of redis-py's exponential backoff, where the n-th
    retry waits ``min(cap, base * 2**n)``."""
    waited, retries = 0.0, 0
    while waited < seconds:
        retries += 1
        waited += min(cap, base * 2**retries)
    return retries


def redis_client(settings: Settings, patient: bool = False) -> redis.Redis:
    """A client with a connection pool (redis-py re-creates the pool after a fork) that retries
    through an outage of about ``gateway_store_wait_s``, or ``worker_store_wait_s`` when
    ``patient`` (the workers' stores). Either retries a lost connection at least once: a
    pooled connection that a restart closed is replaced without the caller seeing it."""
    if patient:
        retry = Retry(
            ExponentialBackoff(cap=BACKOFF_CAP_S, base=BACKOFF_BASE_S),
            retries_within(settings.worker_store_wait_s),
            (redis.ConnectionError, redis.TimeoutError),
        )
    else:
        retry = Retry(
            ExponentialBackoff(cap=BACKOFF_CAP_S, base=BACKOFF_BASE_S),
            max(1, retries_within(settings.gateway_store_wait_s)),
            (redis.ConnectionError,),
        )
    return redis.Redis.from_url(
        settings.redis_url,
        socket_timeout=settings.redis_timeout_s,
        socket_connect_timeout=settings.redis_timeout_s,
        health_check_interval=30,
        retry=retry,
    )


def as_text(reply: bytes | str) -> str:
    """A reply of our clients (which do not decode replies: bytes) as text."""
    return reply.decode() if isinstance(reply, bytes) else reply
