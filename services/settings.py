"""The service's configuration: one ``Settings`` read from ``GD_*`` environment variables.

Shared by the gateway and the workers. Defaults suit a development machine; outside
``development`` nothing secret has a default (API keys must be configured).
"""

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import AliasChoices, Field, SecretStr, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

ROOT = Path(__file__).resolve().parents[1]


REDIS_URL_FILE = "redis-url"  # in make run's var/ while its embedded Valkey runs


class Settings(BaseSettings):
    """Every knob of the gateway and the workers, from ``GD_<NAME>`` variables."""

    model_config = SettingsConfigDict(env_prefix="GD_", extra="ignore")

    environment: Literal["development", "test", "production"] = "development"

    # Job store and broker. ``REDIS_URL`` is accepted too (the usual name in deployments).
    redis_url: str = Field("redis://127.0.0.1:6379/0", validation_alias=AliasChoices("GD_REDIS_URL", "REDIS_URL"))
    broker_url: str | None = None  # defaults to redis_url
    key_prefix: str = "gd:"  # every Redis key of the job store starts with it
    redis_timeout_s: float = Field(5.0, gt=0)  # connecting to Redis, and each command's answer
    # How long a worker's job store retries a Redis that cannot be reached (a restart) before
    # the task gives up, and how long a request waits for it before the gateway answers 503: a
    # restart of the store (about 1 s under make run) must not be a client's error
    # (services/store/connection.py).
    worker_store_wait_s: float = Field(60.0, ge=0)
    gateway_store_wait_s: float = Field(5.0, ge=0)

    # Artifacts: a local folder (shared by gateway and workers on one machine), or, when
    # GD_S3_BUCKET is set, an S3-compatible bucket (MinIO, AWS S3, ...), one key prefix per job.
    storage_dir: Path = ROOT / "var" / "artifacts"
    s3_bucket: str | None = None
    s3_endpoint_url: str | None = None  # None: AWS S3 of s3_region
    s3_region: str = "us-east-1"
    # Both or neither; neither: boto3's own credential chain (AWS_* variables, an instance role).
    s3_access_key_id: str | None = None
    s3_secret_access_key: SecretStr | None = None
    s3_prefix: str = ""  # before each job id, e.g. "artifacts/" to share a bucket
    s3_addressing_style: Literal["path", "virtual", "auto"] = "path"  # MinIO serves path-style URLs
    s3_timeout_s: float = Field(10.0, gt=0)  # connect and read, per request

    # Uploads.
    max_body_bytes: int = Field(20 * 1024 * 1024, gt=0)  # the whole multipart request
    max_pixels: int = Field(40_000_000, gt=0)  # checked from the header, before decoding
    min_side: int = Field(64, gt=0)  # the pipeline's smallest accepted side

    # Job records.
    job_retention_s: int = Field(7 * 24 * 3600, gt=0)
    idempotency_ttl_s: int = Field(24 * 3600, ge=24 * 3600)  # the IETF draft asks for at least 24 h
    retry_after_s: int = Field(2, ge=1)  # the polling interval suggested to clients
    # Where clients reach the API (https://api.example.com): artifact hrefs are absolute under
    # it, webhook payloads' too. Unset, the gateway answers under the address it was asked at,
    # and webhook payloads carry paths.
    public_url: str = Field("", pattern=r"^(https?://[^\s/?#]+(/[^\s?#]*[^\s?#/])?)?$")
    # Per tenant: job submissions per window, and jobs waiting in the queue at once.
    rate_limit_jobs: int = Field(120, gt=0)
    rate_limit_window_s: int = Field(60, gt=0)
    max_queued_jobs: int = Field(2000, gt=0)

    # API keys: ``tenant:sha256hex`` or ``tenant:sha256hex:admin``, comma separated. Keys
    # can also be added to Redis with ``python -m services.gateway.apikeys``.
    api_keys: str = ""
    # A plain-text admin key for development only (tenant "dev").
    dev_api_key: str | None = None

    # Workers.
    landmark_model: Path = ROOT / "models" / "landmarks.onnx"
    inpaint_model: Path = ROOT / "models" / "inpaint.onnx"
    correspondence_model: Path = ROOT / "models" / "correspondence.onnx"  # missing: the warp without it
    model_threads: int = Field(1, gt=0)
    max_attempts: int = Field(3, gt=0)  # deliveries that may die with their worker
    task_soft_time_limit_s: float = Field(300, gt=0)
    task_time_limit_s: int = Field(360, gt=0)
    visibility_timeout_s: int = Field(3600, gt=0)

    # Webhooks: retried with exponential backoff and jitter (30 s doubling to 1 h: about
    # 4.5 hours over 10 attempts). Only public addresses, over https, unless the address is
    # in an allowed network (``127.0.0.0/8`` for local development and the tests).
    webhook_allow_networks: str = ""
    webhook_timeout_s: float = Field(10.0, gt=0)  # each connect, write and read of an attempt
    webhook_deadline_s: float = Field(14.0, gt=0)  # a whole attempt, however the receiver answers (under 15 s)
    webhook_max_attempts: int = Field(10, gt=0)
    webhook_retry_base_s: float = Field(30.0, gt=0)
    webhook_retry_max_s: float = Field(3600.0, gt=0)
    webhook_scan_interval_s: float = Field(15.0, gt=0)  # how often the scheduler looks for due retries

    # A bearer token for GET /metrics (Prometheus' `authorization` credentials); the gateway
    # will not start without one outside development and test, where /metrics is open.
    metrics_token: SecretStr | None = None

    # Logs: "text" for a console, "json" (one object per line, with the job id) for collectors.
    log_format: Literal["text", "json"] = "text"
    log_level: str = "INFO"

    @model_validator(mode="after")
    def _consistent(self) -> "Settings":
        if self.dev_api_key is not None and self.environment != "development":
            raise ValueError("GD_DEV_API_KEY is only allowed with GD_ENVIRONMENT=development")
        if self.task_soft_time_limit_s >= self.task_time_limit_s:
            raise ValueError("GD_TASK_SOFT_TIME_LIMIT_S must be below GD_TASK_TIME_LIMIT_S")
        # A message whose worker is still busy must not be handed to a second worker.
        if self.visibility_timeout_s <= self.task_time_limit_s:
            raise ValueError("GD_VISIBILITY_TIMEOUT_S must exceed GD_TASK_TIME_LIMIT_S")
        if (self.s3_access_key_id is None) != (self.s3_secret_access_key is None):
            raise ValueError("GD_S3_ACCESS_KEY_ID and GD_S3_SECRET_ACCESS_KEY must be set together")
        if self.s3_prefix and (not self.s3_prefix.endswith("/") or self.s3_prefix.startswith("/")):
            raise ValueError(f"GD_S3_PREFIX must end with '/' and not start with one, not {self.s3_prefix!r}")
        if self.s3_endpoint_url is not None and not self.s3_endpoint_url.startswith(("http://", "https://")):
            raise ValueError(f"GD_S3_ENDPOINT_URL must be an http(s) URL, not {self.s3_endpoint_url!r}")
        return self

    @property
    def broker(self) -> str:
        return self.broker_url or self.redis_url


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The process-wide settings, read once from the environment."""
    return Settings()
