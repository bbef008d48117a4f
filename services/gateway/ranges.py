"""Conditional and partial downloads of artifacts (RFC 9110): a strong ``ETag`` per artifact,
``If-None-Match`` answered 304, and one ``Range`` of bytes answered 206 (several ranges are
served whole, as the RFC allows; a range past the end is 416)."""

import hashlib
import re

RANGE = re.compile(r"bytes=(\d*)-(\d*)")


class Unsatisfiable(ValueError):
    pass


def etag(job_id: str, name: str, size: int, created_at: int) -> str:
    """An artifact never changes once written (a job writes each name once; deletion removes
    it), so its job, name, size and the job's creation identify its bytes."""
    digest = hashlib.sha256(f"{job_id}/{name}/{size}/{created_at}".encode()).hexdigest()[:24]
    return f'"{digest}"'


def matches(if_none_match: str | None, tag: str) -> bool:
    """Whether ``If-None-Match`` names ``tag`` (weak comparison, as RFC 9110 asks here) or ``*``."""
    if not if_none_match:
        return False
    given = [t.strip().removeprefix("W/") for t in if_none_match.split(",")]
    return "*" in given or tag in given


def byte_range(header: str | None, size: int) -> tuple[int, int] | None:
    """The ``(first, last)`` bytes (inclusive) that ``Range`` asks of ``size`` bytes; None to
    serve the whole file (no header, several ranges, another unit, a malformed one). Raises
    ``Unsatisfiable`` for a range that starts past the end."""
    if not header:
        return None
    found = RANGE.fullmatch(header.strip())
    if found is None:
        return None
    start, end = found.groups()
    if not start and not end:
        return None
    if not start:  # the last n bytes
        n = int(end)
        if n == 0:
            raise Unsatisfiable(f"bytes=-0 of {size}")
        return max(size - n, 0), size - 1
    first = int(start)
    last = min(int(end), size - 1) if end else size - 1
    if first >= size or (end and int(end) < first):
        raise Unsatisfiable(f"bytes={start}-{end} of {size}")
    return first, last
