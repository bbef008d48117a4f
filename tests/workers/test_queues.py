"""Priorities of the digitize queue: batch jobs behind single jobs, a tenant's backlog behind
other tenants' first jobs."""

from workers.queues import (
    BATCH_PRIORITY,
    BUSY_BATCH_PRIORITY,
    BUSY_PRIORITY,
    FAIR_SHARE,
    INTERACTIVE_PRIORITY,
    PRIORITY_STEPS,
    priority,
    queue_lists,
)


def test_priorities_order_single_jobs_backlogs_and_batches():
    assert [priority(None, n) for n in (0, FAIR_SHARE - 1, FAIR_SHARE, 500)] == [
        INTERACTIVE_PRIORITY,
        INTERACTIVE_PRIORITY,
        BUSY_PRIORITY,
        BUSY_PRIORITY,
    ]
    assert [priority("B", n) for n in (0, FAIR_SHARE)] == [BATCH_PRIORITY, BUSY_BATCH_PRIORITY]
    assert INTERACTIVE_PRIORITY < BUSY_PRIORITY < BATCH_PRIORITY < BUSY_BATCH_PRIORITY  # Redis: 0 first
    assert {INTERACTIVE_PRIORITY, BUSY_PRIORITY, BATCH_PRIORITY, BUSY_BATCH_PRIORITY} == set(PRIORITY_STEPS)
    assert queue_lists("digitize") == ["digitize", "digitize\x06\x163", "digitize\x06\x166", "digitize\x06\x169"]
