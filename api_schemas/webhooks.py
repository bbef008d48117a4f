"""Schemas of the tenant's webhook settings API (``/v1/webhooks``)."""

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field, HttpUrl


class WebhookSecret(BaseModel):
    """The tenant's signing secret; after a rotation the previous one signs too until
    ``previous_valid_until`` (every event then carries two signatures)."""

    secret: str = Field(examples=["whsec_MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw"])
    previous_valid_until: datetime | None = None


class WebhookTarget(BaseModel):
    model_config = ConfigDict(extra="forbid")

    url: HttpUrl = Field(examples=["https://hooks.example.com/garments"])


class WebhookTestResult(BaseModel):
    """One signed ``webhook.test`` event sent to the URL, and what it answered."""

    delivered: bool
    status_code: int | None = None
    error: str | None = None
    duration_ms: float
