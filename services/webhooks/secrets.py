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
        return self.r.hget(self.key, tenant).decode()

    def rotate(self, tenant: str) -> str:
        secret = new_secret()
        self.r.hset(self.key, tenant, secret)
        return secret
