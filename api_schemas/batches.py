"""Schemas of catalog batches (``/v1/batches``): a manifest of SKUs whose photos sit at URLs,
one job of today's kind per item."""

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, HttpUrl, field_validator

from api_schemas.jobs import JobGarment, JobStatus, WebhookStatus, check_metadata

MAX_BATCH_ITEMS = 1000


class BatchItemCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    sku: str = Field(min_length=1, max_length=200, examples=["TS-1042"])
    image_url: str = Field(max_length=2048, examples=["https://cdn.example.com/ts-1042-front.jpg"])
    back_image_url: str | None = Field(
        None, max_length=2048, examples=["https://cdn.example.com/ts-1042-back.jpg"], description="A back view."
    )
    garment: JobGarment = JobGarment.auto
    metadata: Annotated[dict[str, Any], AfterValidator(check_metadata)] = Field(
        default_factory=dict, description="Stored with the item's job (with its `sku`), within the jobs' limits."
    )


class BatchCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    items: list[BatchItemCreate] = Field(min_length=1, max_length=MAX_BATCH_ITEMS)
    webhook_url: HttpUrl | None = Field(
        None,
        max_length=2048,
        description="Gets every item job's event and, once the last of them ends, `batch.completed` with the counts.",
    )

    @field_validator("webhook_url")
    @classmethod
    def _no_credentials(cls, value: HttpUrl | None) -> HttpUrl | None:
        if value is not None and (value.username or value.password):
            raise ValueError("must not carry credentials (user:password@); the webhook signature authenticates us")
        return value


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
    completed_at: datetime | None = Field(None, description="When the last item's job ended.")
    count: int = Field(description="Manifest items.")
    counts: dict[str, int] = Field(description="Jobs by status, and `rejected` items that got no job.")
    progress: float = Field(ge=0.0, le=1.0, description="Share of the items whose job has ended (or was rejected).")
    done: bool
    webhook_url: str | None = None
    webhook: WebhookStatus | None = Field(None, description="The delivery of `batch.completed`.")
    items: list[BatchItem] = Field(description="A page of the items, in manifest order.")
    next_cursor: str | None = Field(None, description="Pass as `cursor` for the next page of items.")


class BatchList(BaseModel):
    items: list[BatchPublic]
    next_cursor: str | None = None


class BatchResult(BaseModel):
    """One item's outcome in a batch export: its job's status, outputs and quality figures."""

    sku: str
    job_id: str | None = None
    status: str = Field(description="The job's status, `rejected` (no job) or `expired`.")
    garments: list[str] = Field(default_factory=list)
    error_code: str | None = None
    error_detail: str | None = None
    warnings: list[str] = Field(default_factory=list)
    artifacts: dict[str, str] = Field(default_factory=dict, description="Artifact name -> href.")
    quality: dict[str, dict[str, float]] = Field(default_factory=dict, description="Per garment type.")


class BatchResults(BaseModel):
    batch_id: str
    done: bool
    items: list[BatchResult]


class BatchEvent(BaseModel):
    """The body of `batch.completed`, sent once the last item's job has ended."""

    type: Literal["batch.completed"]
    timestamp: datetime
    data: BatchPublic = Field(description="The batch with its counts; `items` and `webhook` left out.")
