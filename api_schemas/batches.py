"""Schemas of catalog batches (``/v1/batches``): a manifest of SKUs whose photos sit at URLs,
one job of today's kind per item."""

from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from api_schemas.jobs import JobGarment, JobStatus

MAX_BATCH_ITEMS = 1000


class BatchItemCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    sku: str = Field(min_length=1, max_length=200, examples=["TS-1042"])
    image_url: str = Field(max_length=2048, examples=["https://cdn.example.com/ts-1042-front.jpg"])
    garment: JobGarment = JobGarment.auto
    metadata: dict[str, Any] = Field(default_factory=dict)


class BatchCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    items: list[BatchItemCreate] = Field(min_length=1, max_length=MAX_BATCH_ITEMS)


class BatchItem(BaseModel):
    """One manifest item: its job, or why it got none (a bad item never fails the others)."""

    sku: str
    job_id: str | None = None
    status: JobStatus | None = None
    error: str | None = None


class BatchPublic(BaseModel):
    id: str
    tenant: str
    created_at: datetime
    count: int = Field(description="Manifest items.")
    counts: dict[str, int] = Field(description="Jobs by status, and `rejected` items that got no job.")
    progress: float = Field(ge=0.0, le=1.0, description="Share of the items whose job has ended (or was rejected).")
    done: bool
    items: list[BatchItem] = Field(description="A page of the items, in manifest order.")
    next_cursor: str | None = Field(None, description="Pass as `cursor` for the next page of items.")


class BatchList(BaseModel):
    items: list[BatchPublic]
    next_cursor: str | None = None
