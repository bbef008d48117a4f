"""Per-tenant webhook signing secrets, in the Redis hash ``<prefix>webhook_secrets``.

A rotation keeps the previous secret for an overlap (``ROTATION_OVERLAP_S``, a day by default):
meanwhile every event is signed with both (Standard Webhooks allows several signatures, space
separated), so a receiver can switch to the new secret whenever it likes within the overlap.
Fields: ``<tenant>`` (the current secret), ``<tenant>/previous`` and ``<tenant>/previous_until``
(milliseconds since the epoch); tenant names never hold ``/``.
"""

import time
from dataclasses import dataclass

import redis

from services.webhooks.signing import new_secret

ROTATION_OVERLAP_S = 24 * 3600


@dataclass(frozen=True)
class Secrets:
    current: str
    previous: str | None = None
    previous_until_ms: int | None = None  # the previous one signs until then

    @property
    def signing(self) -> list[str]:
        """The secrets events are signed with now: the current one, then the previous one."""
        return [self.current] + ([self.previous] if self.previous else [])


class SecretStore:
    def __init__(self, client: redis.Redis, prefix: str = "gd:") -> None:
        self.r = client
        self.key = f"{prefix}webhook_secrets"

    def get(self, tenant: str) -> str:
        """The tenant's current secret, created on first use."""
        return self.secrets(tenant).current

    def secrets(self, tenant: str) -> Secrets:
        """The tenant's secrets (created on first use); a previous one past its overlap is dropped."""
        self.r.hsetnx(self.key, tenant, new_secret())
        current, previous, until = self.r.hmget(self.key, [tenant, f"{tenant}/previous", f"{tenant}/previous_until"])
        if not isinstance(current, bytes):  # None: the hash was deleted in between
            raise RuntimeError(f"no webhook secret for tenant {tenant!r}")
        if isinstance(previous, bytes) and isinstance(until, bytes) and int(until) > time.time() * 1000:
            return Secrets(current.decode(), previous.decode(), int(until))
        return Secrets(current.decode())

    def rotate(self, tenant: str, overlap_s: int = ROTATION_OVERLAP_S) -> Secrets:
        """A new current secret; the old one keeps signing for ``overlap_s`` seconds."""
        old = self.get(tenant)
        secret = new_secret()
        until = int(time.time() * 1000) + overlap_s * 1000
        self.r.hset(
            self.key, mapping={tenant: secret, f"{tenant}/previous": old, f"{tenant}/previous_until": str(until)}
        )
        return Secrets(secret, old, until) if overlap_s > 0 else Secrets(secret)
