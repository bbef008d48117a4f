"""``GET /metrics``: the service's figures in the Prometheus text format (version 0.0.4).

Everything is read from Redis at scrape time, so any gateway replica reports the whole
deployment: jobs by status, the depth of the Celery queues, webhook attempts and the stage
durations that the workers record (``services.store.metrics``). No API key: a scraper sends
``GD_METRICS_TOKEN`` as a bearer token, which every environment but development and test must
set (open there, as the probes are).
"""

import hmac
from collections.abc import Iterable

import redis
from fastapi import APIRouter, Request
from fastapi.responses import PlainTextResponse

from services.gateway.deps import BrokerDep, JobStoreDep, MetricsDep, SettingsDep
from services.gateway.problems import ProblemError
from services.store.jobs import JobStore
from services.store.metrics import MetricsStore
from workers.queues import PRIORITY_STEPS, QUEUES, queue_lists

router = APIRouter(tags=["health"])
CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"
# Kombu's Redis transport keeps the messages handed to workers but not acknowledged in one hash.
KOMBU_UNACKED = "unacked"


def _escape(value: str) -> str:
    return value.replace("\\", "\\\\").replace("\n", "\\n").replace('"', '\\"')


def _labels(labels: dict[str, str]) -> str:
    return "{" + ",".join(f'{k}="{_escape(v)}"' for k, v in labels.items()) + "}" if labels else ""


def family(name: str, kind: str, help_text: str, samples: Iterable[tuple[str, dict[str, str], float]]) -> list[str]:
    """The lines of one metric family; ``samples`` are (name suffix, labels, value)."""
    lines = [f"# HELP {name} {help_text}", f"# TYPE {name} {kind}"]
    lines += [f"{name}{suffix}{_labels(labels)} {value:g}" for suffix, labels, value in samples]
    return lines


def queue_depths(broker: redis.Redis) -> tuple[dict[str, int], int]:
    """Messages waiting per queue, and messages delivered but not acknowledged (running)."""
    with broker.pipeline(transaction=False) as pipe:
        for queue in QUEUES:
            for name in queue_lists(queue):
                pipe.llen(name)
        pipe.hlen(KOMBU_UNACKED)
        replies = pipe.execute()
    n = len(PRIORITY_STEPS)
    return {q: sum(replies[i * n : (i + 1) * n]) for i, q in enumerate(QUEUES)}, replies[-1]


def render(jobs: JobStore, metrics: MetricsStore, broker: redis.Redis) -> str:
    """Every metric family, in the text format."""
    depths, unacked = queue_depths(broker)
    lines = family(
        "gd_jobs",
        "gauge",
        "Jobs within the retention period, by status.",
        (("", {"status": s.value}, n) for s, n in jobs.count_by_status().items()),
    )
    lines += family(
        "gd_queue_depth",
        "gauge",
        "Tasks waiting in a Celery queue.",
        (("", {"queue": q}, n) for q, n in depths.items()),
    )
    lines += family(
        "gd_queue_unacked", "gauge", "Tasks handed to a worker and not yet acknowledged (running).", [("", {}, unacked)]
    )
    lines += family(
        "gd_webhook_attempts_total",
        "counter",
        "Webhook delivery attempts, by the delivery state each one left.",
        (("", {"state": s}, n) for s, n in sorted(metrics.webhook_attempts().items())),
    )
    samples: list[tuple[str, dict[str, str], float]] = []
    for stage, histogram in metrics.stage_histograms().items():
        samples += [("_bucket", {"stage": stage, "le": le}, n) for le, n in histogram.buckets]
        samples += [("_sum", {"stage": stage}, histogram.sum), ("_count", {"stage": stage}, histogram.count)]
    lines += family(
        "gd_stage_duration_seconds", "histogram", "Duration of each pipeline stage of succeeded jobs.", samples
    )
    return "\n".join(lines) + "\n"


@router.get(
    "/metrics",
    operation_id="metrics",
    summary="Prometheus metrics",
    response_class=PlainTextResponse,
    responses={200: {"content": {CONTENT_TYPE: {}}, "description": "The Prometheus text format."}},
)
def metrics(
    request: Request, settings: SettingsDep, jobs: JobStoreDep, store: MetricsDep, broker: BrokerDep
) -> PlainTextResponse:
    """Jobs by status, queue depths, webhook attempts and stage durations (with
    `Authorization: Bearer <GD_METRICS_TOKEN>` where a token is set)."""
    if settings.metrics_token is not None:
        sent = request.headers.get("authorization", "")
        expected = "Bearer " + settings.metrics_token.get_secret_value()
        if not hmac.compare_digest(sent.encode(), expected.encode()):
            raise ProblemError(
                401,
                "unauthenticated",
                "send GD_METRICS_TOKEN as `Authorization: Bearer <token>`",
                {"WWW-Authenticate": 'Bearer realm="metrics"'},
            )
    return PlainTextResponse(render(jobs, store, broker), media_type=CONTENT_TYPE)
