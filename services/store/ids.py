"""Job ids that sort by creation time: 48 bits of milliseconds, then 80 random bits.

Written in Crockford base32 (26 characters, the ULID layout), so the lexical order of ids is
their time order. The job store's indexes rely on it: a cursor is an id, a time filter is an
id prefix. Within one process, ids of the same millisecond increase too (the random part is
incremented), so a tenant's jobs list in the order they were submitted.
"""

import re
import secrets
import threading
import time

ALPHABET = "0123456789ABCDEFGHJKMNPQRSTVWXYZ"
ID_PATTERN = re.compile(r"^[0-9A-HJKMNP-TV-Z]{26}$")
TIME_CHARS = 10  # 50 bits; the top two are always zero for 48-bit times


def _encode(value: int, length: int) -> str:
    chars = []
    for _ in range(length):
        value, digit = divmod(value, 32)
        chars.append(ALPHABET[digit])
    return "".join(reversed(chars))


_last = [0, 0]  # the time and random part of this process's latest id
_lock = threading.Lock()


def new_id(now_ms: int | None = None) -> str:
    """A fresh id for a job created at ``now_ms`` (default: now, and after every earlier id)."""
    if now_ms is not None:
        return _encode(now_ms, TIME_CHARS) + _encode(secrets.randbits(80), 16)
    with _lock:
        ms = int(time.time() * 1000)
        if ms <= _last[0]:  # the same millisecond (or the clock stepped back)
            ms, rand = _last[0], _last[1] + 1
            if rand >> 80:
                ms, rand = ms + 1, secrets.randbits(79)
        else:
            rand = secrets.randbits(79)  # leaves room to increment within the millisecond
        _last[:] = [ms, rand]
    return _encode(ms, TIME_CHARS) + _encode(rand, 16)


def id_time_ms(job_id: str) -> int:
    """The creation time in milliseconds encoded in ``job_id``."""
    value = 0
    for char in job_id[:TIME_CHARS]:
        value = value * 32 + ALPHABET.index(char)
    return value


def lowest_id(ms: int) -> str:
    """The smallest id that a job created at ``ms`` can have."""
    return _encode(ms, TIME_CHARS) + "0" * 16


def is_job_id(text: str) -> bool:
    return bool(ID_PATTERN.match(text))
