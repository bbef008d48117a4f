"""RFC 9457 problem details for every error the gateway answers, FastAPI's own included."""

import logging
from collections.abc import Iterable, Mapping
from http import HTTPStatus
from typing import Any

import redis
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from api_schemas.jobs import FieldError, Problem

MEDIA_TYPE = "application/problem+json"
TYPE_PREFIX = "urn:garment-digitizer:problem:"
log = logging.getLogger(__name__)


class ProblemError(StarletteHTTPException):
    """An error answered as a problem: ``kind`` becomes the ``type`` URN. An HTTPException,
    so that FastAPI passes it through unchanged when it is raised while the body is read."""

    def __init__(
        self,
        status: int,
        kind: str,
        detail: str,
        headers: dict[str, str] | None = None,
        errors: list[FieldError] | None = None,
    ) -> None:
        super().__init__(status_code=status, detail=detail, headers=headers)
        self.kind = kind
        self.errors = errors


def problem_response(
    request: Request,
    status: int,
    detail: str | None,
    kind: str | None = None,
    headers: Mapping[str, str] | None = None,
    errors: list[FieldError] | None = None,
) -> JSONResponse:
    problem = Problem(
        type=TYPE_PREFIX + kind if kind else "about:blank",
        title=HTTPStatus(status).phrase,
        status=status,
        detail=detail,
        instance=request.url.path,
        errors=errors,
    )
    return JSONResponse(
        problem.model_dump(exclude_none=True), status_code=status, headers=headers, media_type=MEDIA_TYPE
    )


def validation_problem(raw_errors: Iterable[Mapping[str, Any]]) -> ProblemError:
    """A 422 problem listing each invalid field of FastAPI's or pydantic's errors."""
    errors = []
    for error in raw_errors:
        loc = [part for part in error.get("loc", ()) if part not in ("body", "query", "header", "path")]
        # pydantic prefixes the messages of validators with "Value error, ".
        errors.append(FieldError(loc=loc or ["body"], msg=error.get("msg", "invalid").removeprefix("Value error, ")))
    detail = "; ".join(f"{'.'.join(map(str, e.loc))}: {e.msg}" for e in errors)
    return ProblemError(422, "validation-error", detail, errors=errors)


async def _on_problem(request: Request, exc: ProblemError) -> JSONResponse:
    return problem_response(request, exc.status_code, exc.detail, exc.kind, exc.headers, exc.errors)


async def _on_http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
    phrase = HTTPStatus(exc.status_code).phrase
    detail = exc.detail if exc.detail and exc.detail != phrase else None
    return problem_response(request, exc.status_code, detail, headers=getattr(exc, "headers", None))


async def _on_validation(request: Request, exc: RequestValidationError) -> JSONResponse:
    return await _on_problem(request, validation_problem(list(exc.errors())))


async def _on_store_down(request: Request, exc: redis.RedisError) -> JSONResponse:
    log.error("job store unavailable on %s %s: %s", request.method, request.url.path, exc)
    return problem_response(
        request, 503, "the job store is unavailable; retry later", "store-unavailable", {"Retry-After": "5"}
    )


async def _on_crash(request: Request, exc: Exception) -> JSONResponse:
    log.exception("unhandled error on %s %s", request.method, request.url.path)
    return problem_response(request, 500, "an unexpected error occurred; it has been logged", "internal-error")


def install(app: FastAPI) -> None:
    """Answer every error as ``application/problem+json`` and document it so."""
    # FastAPI's decorator takes a handler of its exception class (Starlette's method is typed
    # for handlers of any exception).
    app.exception_handler(ProblemError)(_on_problem)
    app.exception_handler(StarletteHTTPException)(_on_http)
    app.exception_handler(RequestValidationError)(_on_validation)
    app.exception_handler(redis.ConnectionError)(_on_store_down)
    app.exception_handler(redis.TimeoutError)(_on_store_down)
    app.exception_handler(Exception)(_on_crash)


def document(schema: dict[str, Any]) -> dict[str, Any]:
    """Rewrite the OpenAPI document: every 4xx/5xx is a Problem in ``application/problem+json``
    (FastAPI would list them as ``application/json`` and 422 as its own shape)."""
    ref = {"$ref": "#/components/schemas/Problem"}
    for path in schema.get("paths", {}).values():
        for operation in path.values():
            for code, response in operation.get("responses", {}).items():
                if code[0] in "45":
                    response["content"] = {MEDIA_TYPE: {"schema": ref}}
                    response.setdefault("headers", {})["X-Request-Id"] = REQUEST_ID
                elif code[0] == "2":
                    response.setdefault("headers", {})["X-Request-Id"] = REQUEST_ID
                    if operation.get("operationId") in ACCEPTED:
                        response["headers"] |= ACCEPTED_HEADERS
    for hook in schema.get("webhooks", {}).values():
        for operation in hook.values():  # what a receiver answers us, not a validation of ours
            operation["responses"] = {"2XX": {"description": "Received: a 2xx ends the retries."}}
    components = schema.get("components", {}).get("schemas", {})
    for unused in ("HTTPValidationError", "ValidationError"):
        components.pop(unused, None)
    if "Problem" in components:
        components["Problem"]["externalDocs"] = {"url": "/problems", "description": "Every problem type and job error"}
    return schema


REQUEST_ID = {"schema": {"type": "string"}, "description": "Yours when you sent a plain token, else a new one."}
# The answers that accept a job or a batch for later.
ACCEPTED = {"createJob", "createBatch", "retryJob"}
ACCEPTED_HEADERS = {
    "Location": {"schema": {"type": "string"}, "description": "Where to poll it."},
    "Retry-After": {"schema": {"type": "integer"}, "description": "Seconds to wait before the first poll."},
    "RateLimit-Policy": {"schema": {"type": "string"}, "description": "Your submission quota and window."},
    "RateLimit": {"schema": {"type": "string"}, "description": "Submissions left (r) and seconds to the reset (t)."},
    "Idempotent-Replayed": {
        "schema": {"type": "string", "enum": ["true"]},
        "description": "Present when the Idempotency-Key replayed an earlier request.",
    },
}
