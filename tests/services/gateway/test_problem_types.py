"""Every problem type the gateway can answer and every job error code a job can end with is
documented on ``GET /problems``, which the OpenAPI document links to."""

import ast
import json
import re

from services.gateway.problem_types import JOB_ERRORS, PROBLEMS
from services.settings import ROOT

# calls whose argument names a code: ProblemError(status, "kind", ...), PhotoError(status, "kind",
# ...), JobFailed("code", ...), FetchError("code", ...), self._fail(job_id, "code", ...), and
# code="..." keywords.
POSITIONAL = {"ProblemError": 1, "PhotoError": 1, "JobFailed": 0, "FetchError": 0, "_fail": 1}
PROBLEM_CALLS = ("ProblemError", "PhotoError")


def codes_in_the_source() -> tuple[set[str], set[str]]:
    problems, jobs = set(), set()
    for path in [*(ROOT / "services").rglob("*.py"), *(ROOT / "workers").rglob("*.py")]:
        if "factory" in path.parts:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.Call):
                continue
            name = getattr(node.func, "id", getattr(node.func, "attr", None))
            at = POSITIONAL.get(name)
            if at is not None and len(node.args) > at and isinstance(node.args[at], ast.Constant):
                (problems if name in PROBLEM_CALLS else jobs).add(node.args[at].value)
            for keyword in node.keywords:
                if keyword.arg == "code" and isinstance(keyword.value, ast.Constant):
                    jobs.add(keyword.value.value)
    return problems, jobs


def test_every_code_in_the_source_is_documented():
    problems, jobs = codes_in_the_source()
    assert len(problems) > 20 and len(jobs) > 8
    assert problems <= set(PROBLEMS), problems - set(PROBLEMS)
    assert jobs <= set(JOB_ERRORS), jobs - set(JOB_ERRORS)
    assert all(re.fullmatch(r"[1-5]\d\d( [1-5]\d\d)*", status) for status, _ in PROBLEMS.values())


def test_the_page_lists_them_and_the_openapi_document_links_to_it(gateway):
    with gateway.client(None) as client:
        page = client.get("/problems")
        schema = client.get("/openapi.json").json()
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    for code in PROBLEMS:
        assert f'id="{code}"' in page.text and f"urn:garment-digitizer:problem:{code}" in page.text
    for code in JOB_ERRORS:
        assert f'id="job-{code}"' in page.text
    assert schema["components"]["schemas"]["Problem"]["externalDocs"]["url"] == "/problems"
    assert set(schema["webhooks"]) == {"job.succeeded", "job.failed", "job.canceled", "batch.completed"}
    assert "HTTPValidationError" not in json.dumps(schema)  # every reference resolves (ReDoc refuses dangling ones)
    accepted = schema["paths"]["/v1/jobs"]["post"]["responses"]["202"]["headers"]
    assert {"Location", "Retry-After", "RateLimit", "Idempotent-Replayed", "X-Request-Id"} <= set(accepted)
