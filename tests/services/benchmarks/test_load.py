"""The load generator of the service benchmarks, against the real gateway of the conftest."""

import os

from services.benchmarks.cpus import cpu_seconds
from services.benchmarks.load import LoadResult, run_load
from tests.support.processes import KEYS


def test_percentiles_are_nearest_rank():
    result = LoadResult(duration_s=1.0, connections=1, latencies=[i / 1000 for i in range(100, 0, -1)])
    assert [round(result.percentile_ms(q), 6) for q in (0, 1, 50, 99, 100)] == [1, 1, 50, 99, 100]
    assert result.requests_per_s == 100


def test_keep_alive_load_counts_only_the_measured_window(gateway):
    result = run_load(
        "127.0.0.1",
        gateway.port,
        "/v1/jobs?limit=1",
        {"Authorization": f"Bearer {KEYS['acme']}"},
        connections=3,
        warmup_s=0.3,
        duration_s=0.7,
        probe=lambda: cpu_seconds(gateway.pid),
    )
    assert set(result.statuses) == {200} and sum(result.statuses.values()) == len(result.latencies) > 10
    assert 0 < result.percentile_ms(50) <= result.percentile_ms(99) < 1000
    # The gateway worked during the window; this process's CPU is counted over the window only.
    assert result.probed > 0 and 0 < result.client_cpu_s < 0.7 * (os.cpu_count() or 1)


def test_answers_other_than_200_are_counted(gateway):
    result = run_load(
        "127.0.0.1",
        gateway.port,
        "/v1/jobs/01ARZ3NDEKTSV4RRFFQ69G5FAV",
        {"Authorization": f"Bearer {KEYS['acme']}"},
        connections=1,
        warmup_s=0.0,
        duration_s=0.3,
    )
    assert set(result.statuses) == {404} and result.statuses[404] == len(result.latencies) > 0
