"""Schemathesis against the gateway's own OpenAPI document, over real HTTP (the uvicorn
gateway and Valkey of the conftest): requests generated from the schema, valid and invalid,
with a tenant's key, must never get a 5xx, and every answer must be one the schema lists, in
the media type and shape it declares (problems as ``application/problem+json``); invalid
data must be refused, a request without the key must be too, and a method the path does not
have must get a 405.

Each operation is a Hypothesis test of its own (a subtest), built from schemathesis's
strategies: schemathesis's pytest loader (``from_fixture``) reads a private attribute that
pytest 9 no longer has."""

from collections import Counter

import hypothesis
import pytest
import schemathesis
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    ignored_auth,
    negative_data_rejection,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
    unsupported_method,
)

from tests.support.images import encode
from tests.support.processes import KEYS

CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    negative_data_rejection,
    ignored_auth,
    unsupported_method,
]
# Per operation and mode: about 20 s for the module on two busy cores (150 found nothing more).
MAX_EXAMPLES = 25
AUTH = {"Authorization": f"Bearer {KEYS['acme']}"}


@pytest.fixture(scope="module")
def api_schema(gateway) -> schemathesis.BaseSchema:
    """The OpenAPI document the running gateway serves, aimed at that gateway. Every request
    carries the key (``ignored_auth`` checks the requests without it), and unknown query
    parameters are not counted as invalid data: the gateway ignores them, as HTTP APIs do."""
    schema = schemathesis.openapi.from_url(gateway.base_url + "/openapi.json")
    schema.config.generation.update(allow_extra_parameters=False, with_security_parameters=False)
    return schema


@pytest.fixture(scope="module")
def job_id(gateway) -> str:
    """A queued job of the tenant (no worker runs here), for the operations on one job."""
    with gateway.client() as client:
        response = client.post("/v1/jobs", files={"image": ("a.jpg", encode("JPEG"))})
    assert response.status_code == 202, response.text
    return response.json()["id"]


def has_inputs(operation: schemathesis.APIOperation) -> bool:
    """Whether there is anything to make invalid (the probes take no parameters)."""
    return any(len(part) for part in (operation.path_parameters, operation.query, operation.headers)) or bool(
        list(operation.body)
    )


def conforms(operation: schemathesis.APIOperation, mode: GenerationMode, **fixed: dict[str, str]) -> Counter[int]:
    """Send ``MAX_EXAMPLES`` generated requests to ``operation`` (``fixed``: parameters not to
    generate, as ``as_strategy`` takes them); raises at the first answer that fails a check,
    after Hypothesis has shrunk it. Returns how often each status came."""
    statuses: Counter[int] = Counter()

    @hypothesis.given(case=operation.as_strategy(generation_mode=mode, **fixed))
    @hypothesis.settings(
        max_examples=MAX_EXAMPLES,
        deadline=None,
        database=None,
        derandomize=True,
        phases=[hypothesis.Phase.explicit, hypothesis.Phase.generate, hypothesis.Phase.shrink],
        suppress_health_check=list(hypothesis.HealthCheck),
    )
    def check(case: schemathesis.Case) -> None:
        response = case.call(headers=AUTH, timeout=10)
        statuses[response.status_code] += 1
        case.validate_response(response, checks=CHECKS, headers=AUTH)

    check()
    return statuses


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_generated_requests_get_answers_the_schema_lists(api_schema, mode, subtests):
    operations = [result.ok() for result in api_schema.get_all_operations()]
    assert {op.label for op in operations} >= {
        "POST /v1/jobs",
        "GET /v1/jobs",
        "GET /v1/jobs/{job_id}",
        "GET /readyz",
        "GET /v1/admin/overview",
    }
    answered = {}
    for operation in operations:
        if mode is GenerationMode.NEGATIVE and not has_inputs(operation):
            continue
        with subtests.test(operation=operation.label):
            answered[operation.label] = conforms(operation, mode)
    if mode is GenerationMode.POSITIVE:
        # The key was sent: the tenant's listing answers, an admin-only view refuses it.
        assert answered["GET /v1/jobs"][200] > 0
        assert set(answered["GET /v1/admin/overview"]) == {403}


def test_requests_on_an_existing_job_get_answers_the_schema_lists(api_schema, job_id, subtests):
    """The same, with the path's ``job_id`` that of a real job (generated ids are all 404s)."""
    operations = [result.ok() for result in api_schema.get_all_operations()]
    on_a_job = [op for op in operations if "{job_id}" in op.path]
    assert len(on_a_job) == 7  # the artifact route answers GET and HEAD
    answered = {}
    for operation in on_a_job:
        with subtests.test(operation=operation.label):
            answered[operation.label] = conforms(operation, GenerationMode.POSITIVE, path_parameters={"job_id": job_id})
    assert set(answered["GET /v1/jobs/{job_id}"]) == {200}  # nothing left to generate: one request
    assert answered["POST /v1/jobs/{job_id}/cancel"][200] > 0  # canceled, then canceled again
    assert set(answered["DELETE /v1/jobs/{job_id}"]) == {200}  # a tombstone, then the same tombstone
