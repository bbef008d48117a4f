"""Idempotency keys (IETF draft "The Idempotency-Key HTTP Header Field").

A key is scoped to its tenant and remembered with the fingerprint of the request that first
used it and the job that request created, for ``ttl_s`` seconds (at least 24 h) once the job is
accepted (``confirm``). Until then the claim lives ``PENDING_TTL_S``: a request that dies or
times out half way (its store frozen) leaves the key in flight for minutes, not for a day.
"""

import hashlib
import json
from dataclasses import dataclass

import redis

MAX_KEY_LENGTH = 255
PENDING_TTL_S = 120


@dataclass(frozen=True)
class Claim:
    job_id: str
    new: bool  # this request is the first with the key: create ``job_id``
    same_request: bool  # the key's first request had the same fingerprint


class IdempotencyStore:
    def __init__(self, client: redis.Redis, prefix: str = "gd:", ttl_s: int = 24 * 3600) -> None:
        self.r = client
        self.prefix = prefix
        self.ttl_s = ttl_s

    def _key(self, tenant: str, key: str) -> str:
        digest = hashlib.sha256(key.encode()).hexdigest()
        return f"{self.prefix}idem:{tenant}:{digest}"

    def claim(self, tenant: str, key: str, fingerprint: str, job_id: str) -> Claim:
        """Bind ``key`` to ``job_id`` unless it is bound already; say to which job it is."""
        redis_key = self._key(tenant, key)
        value = json.dumps({"fingerprint": fingerprint, "job_id": job_id})
        while True:
            if self.r.set(redis_key, value, nx=True, ex=PENDING_TTL_S):
                return Claim(job_id=job_id, new=True, same_request=True)
            stored = self.r.get(redis_key)
            if stored is not None:  # else it expired just now: claim again
                first = json.loads(stored)
                return Claim(job_id=first["job_id"], new=False, same_request=first["fingerprint"] == fingerprint)

    def bind(self, tenant: str, key: str, fingerprint: str, job_id: str) -> None:
        """Point a claimed key at what its request made (a batch), for the full ``ttl_s``."""
        value = json.dumps({"fingerprint": fingerprint, "job_id": job_id})
        self.r.set(self._key(tenant, key), value, ex=self.ttl_s)

    def confirm(self, tenant: str, key: str) -> None:
        """Keep a claimed key for the full ``ttl_s``: its job was accepted."""
        self.r.expire(self._key(tenant, key), self.ttl_s)

    def release(self, tenant: str, key: str) -> None:
        """Forget a key whose request failed before creating its job, so a retry can work."""
        self.r.delete(self._key(tenant, key))
