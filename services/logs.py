"""Process logging of the gateway and the workers: one line per record, as text for a console
or as one JSON object for a log collector (``GD_LOG_FORMAT=json``), each carrying the id of
the job being handled, if there is one, and in the gateway the request's ``X-Request-Id``.

The job id comes from the record's ``job_id`` attribute (``log.info(..., extra={"job_id":
...})``) or else from ``current_job``, which the gateway sets per request and the workers
per task.
"""

import json
import logging
import sys
from contextvars import ContextVar
from datetime import UTC, datetime

from services.settings import Settings

current_job: ContextVar[str | None] = ContextVar("current_job", default=None)
current_request: ContextVar[str | None] = ContextVar("current_request", default=None)
TEXT_FORMAT = "%(asctime)s %(levelname)s %(service)s %(name)s%(job_tag)s%(request_tag)s: %(message)s"
# Servers that install their own handlers; their records go to the root handler instead.
FOREIGN_LOGGERS = ("uvicorn", "uvicorn.error", "uvicorn.access", "celery", "celery.task", "celery.redirected")


class JobContext(logging.Filter):
    """Adds ``job_id``, ``job_tag`` (`` [id]`` or nothing), ``request_id``, ``request_tag``
    (`` req=id`` or nothing) and ``service`` to every record."""

    def __init__(self, service: str) -> None:
        super().__init__()
        self.service = service

    def filter(self, record: logging.LogRecord) -> bool:
        job_id = getattr(record, "job_id", None) or current_job.get()
        record.job_id = job_id
        record.job_tag = f" [{job_id}]" if job_id else ""
        request_id = current_request.get()
        record.request_id = request_id
        record.request_tag = f" req={request_id}" if request_id else ""
        record.service = self.service
        return True


class JsonFormatter(logging.Formatter):
    """One JSON object per record: ``ts``, ``level``, ``service``, ``logger``, ``msg``, and
    ``job_id`` / ``request_id`` / ``exc`` where there is one."""

    def format(self, record: logging.LogRecord) -> str:
        entry = {
            "ts": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname,
            "service": getattr(record, "service", None),
            "pid": record.process,
            "logger": record.name,
            "msg": record.getMessage(),
        }
        job_id = getattr(record, "job_id", None)  # from the call's extra=, not a LogRecord field
        if job_id:
            entry["job_id"] = job_id
        request_id = getattr(record, "request_id", None)
        if request_id:
            entry["request_id"] = request_id
        if record.exc_info:
            entry["exc"] = self.formatException(record.exc_info)
        return json.dumps(entry, ensure_ascii=False, default=str)


def configure_logging(settings: Settings, service: str, level: str | int | None = None) -> None:
    """Route every record of the process to one stderr handler in the configured format
    (idempotent: the handler replaces any earlier one)."""
    handler = logging.StreamHandler(sys.stderr)
    handler.addFilter(JobContext(service))
    handler.setFormatter(JsonFormatter() if settings.log_format == "json" else logging.Formatter(TEXT_FORMAT))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(level or settings.log_level.upper())
    for name in FOREIGN_LOGGERS:
        logger = logging.getLogger(name)
        if logger.handlers:  # one without handlers nor propagation was silenced (--no-access-log)
            logger.handlers.clear()
            logger.propagate = True
