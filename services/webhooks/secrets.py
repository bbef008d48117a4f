"""Per-tenant webhook signing secrets, in the Redis hash ``<prefix>webhook_secrets``."""

import redis

from services.webhooks.signing import new_secret


class SecretStore:
    def __init__(self, client: redis.Redis, prefix: str = "gd:") -> None:
        self.r = client
        self.key = f"{prefix}webhook_secrets"

    def get(self, tenant: str) -> str:
        """The tenant's secret, created on first use."""
        self.r.hsetnx(self.key, tenant, new_secret())
        secret = self.r.hget(self.key, tenant)
        if not isinstance(secret, bytes):  # None: the hash was deleted in between
            raise RuntimeError(f"no webhook secret for tenant {tenant!r}")
        return secret.decode()

    def rotate(self, tenant: str) -> str:
        secret = new_secret()
        self.r.hset(self.key, tenant, secret)
        return secret
