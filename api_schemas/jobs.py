"""Wire models of the Job API (v1): what clients send and what the gateway answers."""

import json
import posixpath
import re
from datetime import datetime
from enum import StrEnum
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, HttpUrl, field_validator

MAX_METADATA_BYTES = 16 * 1024
MAX_METADATA_DEPTH = 32  # nesting of objects and arrays; far deeper cannot be stored or served back
_ISO_DATETIME = re.compile(r"\d{4}-\d{2}-\d{2}[Tt ]\d{2}:\d{2}")


def _iso_8601(value: Any) -> Any:
    """Text must be an ISO 8601 date and time: pydantic alone also takes a number of seconds
    ("6") or a bare date, which the API does not promise."""
    if isinstance(value, str) and not _ISO_DATETIME.match(value):
        raise ValueError("expected an ISO 8601 date and time, such as 2026-01-31T12:00:00Z")
    return value


# A moment given as text (a query parameter): ISO 8601 date and time, with or without offset.
IsoDateTime = Annotated[datetime, BeforeValidator(_iso_8601)]


class JobStatus(StrEnum):
    queued = "queued"
    running = "running"
    succeeded = "succeeded"
    failed = "failed"
    canceled = "canceled"

    @property
    def terminal(self) -> bool:
        return self in (JobStatus.succeeded, JobStatus.failed, JobStatus.canceled)


class JobGarment(StrEnum):
    """The garment asked for: ``auto`` (every supported garment found), a category (``top``,
    ``bottom``: its type is chosen) or a type (forced)."""

    auto = "auto"
    top = "top"
    bottom = "bottom"
    tshirt = "tshirt"
    long_sleeve = "long_sleeve"
    tank_top = "tank_top"
    trousers = "trousers"
    shorts = "shorts"


AvatarBody = Literal[
    "default", "female_slim", "female_average", "female_heavy", "male_slim", "male_average", "male_heavy"
]
InpaintMethod = Literal["auto", "network", "telea", "ns", "fsr", "offset", "ring"]
BackStrategy = Literal["plain", "mirror", "copy", "tile", "inpaint"]


class JobOptions(BaseModel):
    """How a job is digitized (the CLI's options); every field has the service's default."""

    model_config = ConfigDict(extra="forbid")

    body: AvatarBody = Field("default", description="The avatar body preset that `outfit.glb` dresses.")
    atlas_size: Literal[256, 512, 1024, 2048] = Field(1024, description="The atlas' side in pixels.")
    inpaint: InpaintMethod = Field(
        "auto", description="How hidden texels are filled: `auto` (now `ring`, the fastest of the best) or one."
    )
    back: BackStrategy = Field(
        "plain",
        description="The back panels without a back photo: `plain` the front's fabric the same way round without "
        "its prints (logos, words, chest motifs; their place inpainted), `mirror` the front as seen through the "
        "cloth, `copy` the front as it is, `tile` a patch of it repeated, `inpaint` all filled.",
    )


class JobCreate(BaseModel):
    """The form fields of ``POST /v1/jobs`` besides the image files."""

    model_config = ConfigDict(extra="forbid")

    garment: JobGarment = JobGarment.auto
    webhook_url: HttpUrl | None = Field(None, max_length=2048, description="Called when the job ends.")
    image_url: HttpUrl | None = Field(
        None, max_length=2048, description="The photo's address, fetched by the worker (instead of `image`)."
    )
    back_image_url: HttpUrl | None = Field(
        None, max_length=2048, description="The back photo's address (instead of `back_image`)."
    )
    metadata: dict[str, Any] = Field(
        default_factory=dict,
        description=f"A JSON object (at most {MAX_METADATA_BYTES} bytes) stored with the job and returned as is.",
        examples=[{"sku": "TS-1042", "color": "navy"}],
    )
    options: JobOptions = Field(default_factory=JobOptions)

    @field_validator("webhook_url", "image_url", "back_image_url")
    @classmethod
    def _no_credentials(cls, value: HttpUrl | None) -> HttpUrl | None:
        """Credentials in the URL would be shown back in every read of the job and the dashboard."""
        if value is not None and (value.username or value.password):
            raise ValueError("must not carry credentials (user:password@); the webhook signature authenticates us")
        return value

    @field_validator("metadata", mode="before")
    @classmethod
    def _parse_metadata(cls, value: Any) -> Any:
        """Multipart carries the metadata as JSON text; it must decode to an object."""
        if value is None or value == "":
            return {}
        if isinstance(value, (str, bytes)):
            text = value.encode() if isinstance(value, str) else value
            if len(text) > MAX_METADATA_BYTES:
                raise ValueError(f"{len(text)} bytes of JSON; at most {MAX_METADATA_BYTES} are allowed")
            depth = json_depth(text)
            if depth > MAX_METADATA_DEPTH:
                raise ValueError(f"nested {depth} levels deep; at most {MAX_METADATA_DEPTH} are allowed")
            try:
                value = json.loads(text, parse_constant=_refuse_constant)
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise ValueError(f"not valid JSON ({exc})") from exc
            if not isinstance(value, dict):
                raise ValueError(f"must be a JSON object, not {type(value).__name__}")
        return value


def check_metadata(value: dict[str, Any]) -> dict[str, Any]:
    """Metadata sent as a JSON object (not text) within the same size and nesting limits."""
    try:
        text = json.dumps(value, separators=(",", ":")).encode()
    except (RecursionError, ValueError) as exc:
        raise ValueError(f"cannot be stored as JSON ({type(exc).__name__})") from None
    if len(text) > MAX_METADATA_BYTES:
        raise ValueError(f"{len(text)} bytes of JSON; at most {MAX_METADATA_BYTES} are allowed")
    depth = json_depth(text)
    if depth > MAX_METADATA_DEPTH:
        raise ValueError(f"nested {depth} levels deep; at most {MAX_METADATA_DEPTH} are allowed")
    return value


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"not valid JSON ({name} is not a JSON number)")


def json_depth(text: bytes) -> int:
    """How deeply the objects and arrays of JSON ``text`` nest, found by scanning (no parser's
    recursion): brackets inside strings do not count."""
    depth = deepest = 0
    in_string = escaped = False
    for byte in text:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:  # backslash
                escaped = True
            elif byte == 0x22:  # quote
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x7B, 0x5B):  # { [
            depth += 1
            deepest = max(deepest, depth)
        elif byte in (0x7D, 0x5D):  # } ]
            depth -= 1
    return deepest


class JobError(BaseModel):
    """Why a job failed: a stable code and a sentence for people."""

    code: str = Field(examples=["model-missing", "no-garment", "unsupported-garment", "worker-lost", "timeout"])
    detail: str


class InputArtifact(StrEnum):
    """The artifact names of the uploaded photos; each member is named after the form field
    that carries its photo (``image``, ``back_image``)."""

    image = "input_image"
    back_image = "input_back_image"


# The content types of the output artifacts by suffix; the inputs have their image format's.
OUTPUT_CONTENT_TYPES = {".png": "image/png", ".glb": "model/gltf-binary", ".json": "application/json"}
DEFAULT_CONTENT_TYPE = "application/octet-stream"


def output_content_type(name: str) -> str:
    """The content type of the output artifact ``name``, by its suffix."""
    return OUTPUT_CONTENT_TYPES.get(posixpath.splitext(name)[1], DEFAULT_CONTENT_TYPE)


class ArtifactEntry(BaseModel):
    """A file of a job, as its record lists it."""

    name: str = Field(examples=["atlas.png"])
    content_type: str = Field(examples=["image/png"])
    size: int


class Artifact(ArtifactEntry):
    """A file of a job, with the path to download it from."""

    href: str = Field(examples=["/v1/jobs/01JF2W3K5V6Q9R8T7Y6X5W4V3U/artifacts/atlas.png"])


class GarmentInfo(BaseModel):
    """A digitized garment's category, how its type was chosen and how sure the network is."""

    category: str = Field(examples=["top"])
    type_source: str = Field(
        "given",
        examples=["network"],
        description="`network` (the landmark network's type head chose it), `forced` (the job asked for the "
        "type), `default` (the category's default type: a top the type head is not sure is a long sleeve, "
        "or any category with a network without a type head), `given` (landmarks supplied by the caller).",
    )
    confidence: float | None = Field(
        None, examples=[0.97], description="The network's probability of this type within its category."
    )


class JobResult(BaseModel):
    """What the pipeline reports: detected garments, stage timings and quality figures."""

    garments: list[str] = Field(default_factory=list, description="The digitized garment types.")
    types: dict[str, GarmentInfo] = Field(default_factory=dict, description="Each garment type's category.")
    inpainting: dict[str, str] | str | None = Field(
        None,
        examples=[{"tshirt": "network", "trousers": "ring"}],
        description="The hole fill that ran on each garment type: `network`, or a classical one (`ring`, `offset`, "
        "...); a single name in jobs of earlier versions.",
    )
    timings_ms: dict[str, float] = Field(default_factory=dict)
    quality: dict[str, dict[str, float]] = Field(default_factory=dict)
    warnings: list[str] = Field(
        default_factory=list, examples=[["tshirt: back photo not used: only 2 usable landmarks for tshirt"]]
    )
    versions: dict[str, Any] = Field(
        default_factory=dict,
        examples=[
            {
                "landmarks": "sha256:3f1c0a9e7b2d",
                "inpaint": None,
                "correspondence": "sha256:5d2e8f1a0c3b",
                "templates": {"tshirt": "sha256:9a8b7c6d5e4f"},
            }
        ],
        description="The models and templates that made the result (the start of each file's SHA-256).",
    )


class WebhookEvent(StrEnum):
    """The event a job's webhook delivers when the job ends."""

    succeeded = "job.succeeded"
    failed = "job.failed"
    canceled = "job.canceled"
    batch_completed = "batch.completed"


class DeliveryState(StrEnum):
    """Where the delivery of a job's event stands."""

    pending = "pending"  # an attempt is due (the first, or a retry)
    delivered = "delivered"
    failed = "failed"  # given up: out of attempts, or the URL is not allowed
    disabled = "disabled"  # the endpoint answered 410 Gone, for this job or an earlier one


class WebhookAttempt(BaseModel):
    at: datetime
    status_code: int | None = Field(None, description="The endpoint's answer; none when it could not be reached.")
    error: str | None = None
    duration_ms: float


class WebhookStatus(BaseModel):
    """Delivery of the job's event (``job.succeeded``, ``job.failed``, ``job.canceled``) or the
    batch's (``batch.completed``) to its webhook_url."""

    event: WebhookEvent = Field(examples=["job.succeeded"])
    state: DeliveryState = Field(
        description="pending, delivered, failed (gave up) or disabled (the endpoint answered 410)",
        examples=["delivered"],
    )
    attempts: list[WebhookAttempt] = Field(default_factory=list)
    next_attempt_at: datetime | None = None


class JobPublic(BaseModel):
    """A job as the API shows it."""

    id: str = Field(examples=["01JF2W3K5V6Q9R8T7Y6X5W4V3U"])
    tenant: str
    status: JobStatus
    garment: JobGarment
    stage: str | None = Field(None, description="The pipeline stage of a running job.", examples=["landmarks"])
    progress: float = Field(0.0, ge=0.0, le=1.0)
    attempts: int = Field(0, description="How many times a worker has started the job.")
    cancel_requested: bool = False
    metadata: dict[str, Any] = Field(default_factory=dict)
    webhook_url: str | None = None
    image_url: str | None = Field(None, description="Where the worker fetched the photo from, if it was given by URL.")
    back_image_url: str | None = Field(None, description="Where it fetched the back photo from, likewise.")
    created_at: datetime
    updated_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None
    error: JobError | None = None
    result: JobResult | None = None
    artifacts: list[Artifact] = Field(default_factory=list)
    webhook: WebhookStatus | None = None
    options: JobOptions = Field(default_factory=JobOptions)
    deleted_at: datetime | None = Field(
        None, description="When the job's photos, outputs and metadata were deleted (the record is a tombstone)."
    )
    batch_id: str | None = Field(None, description="The catalog batch the job belongs to.")
    retry_of: str | None = Field(None, description="The job this one retries (`POST /v1/jobs/{id}/retry`).")


class JobList(BaseModel):
    """One page of jobs, newest first; pass ``next_cursor`` as ``cursor`` for the next."""

    items: list[JobPublic]
    next_cursor: str | None = None


class FieldError(BaseModel):
    loc: list[str | int]
    msg: str


class Problem(BaseModel):
    """RFC 9457 problem details (``application/problem+json``)."""

    type: str = Field(
        "about:blank",
        examples=["urn:garment-digitizer:problem:body-too-large"],
        description="A URN naming the problem; `GET /problems` documents each one.",
    )
    title: str = Field(examples=["Content Too Large"])
    status: int = Field(examples=[413])
    detail: str | None = Field(None, examples=["the request body exceeds the limit of 20971520 bytes"])
    instance: str | None = Field(None, examples=["/v1/jobs"])
    errors: list[FieldError] | None = Field(None, description="Each invalid field, for validation problems.")


class JobEvent(BaseModel):
    """The body of a job's webhook: signed with the Standard Webhooks headers."""

    type: Literal["job.succeeded", "job.failed", "job.canceled"]
    timestamp: datetime
    data: JobPublic = Field(description="The job as `GET /v1/jobs/{id}` shows it, without its `webhook`.")
