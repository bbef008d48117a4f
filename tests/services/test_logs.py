"""Log lines as text or JSON, tagged with the job being handled."""

import json
import logging
import sys

from services.logs import TEXT_FORMAT, JobContext, JsonFormatter, current_job


def record(message: str, exc_info=None, **extra) -> logging.LogRecord:
    rec = logging.LogRecord("workers.digitize", logging.INFO, __file__, 1, message, (), exc_info)
    rec.__dict__.update(extra)
    JobContext("worker").filter(rec)
    return rec


def test_json_lines_carry_the_current_job():
    token = current_job.set("01ARZ3NDEKTSV4RRFFQ69G5FAV")
    try:
        line = JsonFormatter().format(record("job started"))
    finally:
        current_job.reset(token)
    entry = json.loads(line)
    assert "\n" not in line
    assert entry["msg"] == "job started" and entry["level"] == "INFO" and entry["service"] == "worker"
    assert entry["job_id"] == "01ARZ3NDEKTSV4RRFFQ69G5FAV" and entry["logger"] == "workers.digitize"
    assert "job_id" not in json.loads(JsonFormatter().format(record("no job here")))


def test_explicit_job_id_and_exceptions():
    try:
        raise ValueError("bad\nphoto")
    except ValueError:
        rec = record("failed", exc_info=sys.exc_info(), job_id="01ARZ3NDEKTSV4RRFFQ69G5FAW")
    line = JsonFormatter().format(rec)
    entry = json.loads(line)
    assert "\n" not in line and entry["job_id"].endswith("FAW") and "ValueError: bad" in entry["exc"]
    assert "[01ARZ3NDEKTSV4RRFFQ69G5FAW]: failed" in logging.Formatter(TEXT_FORMAT).format(rec)


def test_records_name_the_request_being_answered():
    from services.logs import current_request

    token = current_request.set("req-42")
    try:
        rec = record("job deleted")
    finally:
        current_request.reset(token)
    assert json.loads(JsonFormatter().format(rec))["request_id"] == "req-42"
    assert "workers.digitize req=req-42: job deleted" in logging.Formatter(TEXT_FORMAT).format(rec)
    assert "request_id" not in json.loads(JsonFormatter().format(record("outside a request")))
