"""Service figures kept in Redis, so that every worker process adds to the same counters and
any gateway can report them on ``GET /metrics``.

Layout (under the key prefix):

- ``metrics:stages``: the set of stage names seen;
  ``metrics:stage:<stage>``: a hash holding one Prometheus histogram of that stage's
  durations: a cumulative count per bucket bound (field = the bound in seconds, ``+Inf``
  counts every observation) and ``sum`` (seconds).
- ``metrics:webhook_attempts``: a hash of webhook attempt counts by the delivery state the
  attempt left (``delivered``, ``pending`` (to be retried), ``failed``, ``disabled``).

Counters live as long as the Redis data; Prometheus handles resets of counters.
"""

from dataclasses import dataclass

import redis

from api_schemas.jobs import DeliveryState
from services.store.connection import as_text

# Seconds: pipeline stages take from milliseconds (decode) to minutes (a slow worker).
BUCKETS_S = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0)
INF = "+Inf"


def bound_label(bound: float) -> str:
    return f"{bound:g}"


@dataclass(frozen=True)
class Histogram:
    """Cumulative bucket counts (``(bound label, count)``, ending with ``+Inf``) and the sum."""

    buckets: list[tuple[str, int]]
    sum: float

    @property
    def count(self) -> int:
        return self.buckets[-1][1]


class MetricsStore:
    def __init__(self, client: redis.Redis, prefix: str = "gd:") -> None:
        self.r = client
        self.stages_key = f"{prefix}metrics:stages"
        self.stage_prefix = f"{prefix}metrics:stage:"
        self.webhooks_key = f"{prefix}metrics:webhook_attempts"

    def observe_stages(self, durations_ms: dict[str, float]) -> None:
        """Add one job's stage durations (milliseconds, by stage name)."""
        with self.r.pipeline(transaction=False) as pipe:
            for stage, ms in durations_ms.items():
                seconds = ms / 1000
                key = self.stage_prefix + stage
                pipe.sadd(self.stages_key, stage)
                for bound in BUCKETS_S:
                    if seconds <= bound:
                        pipe.hincrby(key, bound_label(bound), 1)
                pipe.hincrby(key, INF, 1)
                pipe.hincrbyfloat(key, "sum", seconds)
            pipe.execute()

    def count_webhook_attempt(self, state: DeliveryState) -> None:
        """Count a webhook attempt by the delivery state it left."""
        self.r.hincrby(self.webhooks_key, state, 1)

    def stage_histograms(self) -> dict[str, Histogram]:
        """Every stage's histogram, by stage name."""
        stages = sorted(as_text(m) for m in self.r.smembers(self.stages_key))
        with self.r.pipeline(transaction=False) as pipe:
            for stage in stages:
                pipe.hgetall(self.stage_prefix + stage)
            rows = pipe.execute()
        histograms = {}
        for stage, row in zip(stages, rows, strict=True):
            fields = {as_text(k): as_text(v) for k, v in row.items()}
            buckets = [(label, int(fields.get(label, 0))) for label in map(bound_label, BUCKETS_S)]
            buckets.append((INF, int(fields.get(INF, 0))))
            histograms[stage] = Histogram(buckets, float(fields.get("sum", 0.0)))
        return histograms

    def webhook_attempts(self) -> dict[str, int]:
        """Webhook attempts so far, by the delivery state each one left."""
        return {as_text(k): int(v) for k, v in self.r.hgetall(self.webhooks_key).items()}
