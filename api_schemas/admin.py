"""Wire models of the admin API (``/v1/admin``): what the dashboard shows besides the jobs."""

from datetime import datetime

from pydantic import BaseModel, Field

from api_schemas.jobs import JobStatus


class ActiveTask(BaseModel):
    """A task a worker is running now."""

    task: str = Field(examples=["digitize.run"])
    job_id: str | None = Field(None, examples=["01JF2W3K5V6Q9R8T7Y6X5W4V3U"])


class WorkerStatus(BaseModel):
    """A Celery worker as its last heartbeat described it."""

    name: str = Field(examples=["celery@worker-1"])
    pid: int
    queues: list[str] = Field(examples=[["digitize", "webhooks"]])
    concurrency: int = Field(description="Pool processes, so tasks it can run at once.")
    started_at: datetime
    seen_at: datetime = Field(description="Time of the last heartbeat.")
    active: list[ActiveTask] = Field(default_factory=list)


class QueueDepth(BaseModel):
    """Tasks waiting in each Celery queue, and those handed to workers but not yet acknowledged."""

    waiting: dict[str, int] = Field(examples=[{"digitize": 3, "webhooks": 0}])
    unacked: int = Field(description="Tasks running (or reserved) on workers.")


class AdminOverview(BaseModel):
    """The state of the whole deployment, for the dashboard."""

    jobs: dict[JobStatus, int] = Field(description="Jobs within the retention period, by status.")
    queues: QueueDepth
    workers: list[WorkerStatus] = Field(description="Workers whose heartbeat is recent, by name.")
    heartbeat_ttl_s: int = Field(description="A worker silent for this long is no longer listed.")
