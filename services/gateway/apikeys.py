"""API keys: bearer tokens, stored only as their SHA-256, each bound to a tenant.

Keys come from ``GD_API_KEYS`` (``tenant:sha256hex[:admin]``, comma separated) or from the
Redis hash ``<prefix>apikeys`` managed by this module's command line::

    python -m services.gateway.apikeys add --tenant acme [--admin]   # prints the new token once
    python -m services.gateway.apikeys list
    python -m services.gateway.apikeys revoke SHA256_PREFIX
    python -m services.gateway.apikeys hash TOKEN                    # for GD_API_KEYS
    python -m services.gateway.apikeys webhook-secret --tenant acme [--rotate]
"""

import argparse
import hashlib
import hmac
import json
import os
import re
import secrets
import sys
from dataclasses import dataclass
from pathlib import Path

import redis

from services.settings import REDIS_URL_FILE, ROOT, Settings, get_settings
from services.store.connection import as_text, redis_client
from services.webhooks.secrets import SecretStore

TENANT_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_-]{0,62}$")
HASH_PATTERN = re.compile(r"^[0-9a-f]{64}$")
DEV_TENANT = "dev"


@dataclass(frozen=True)
class Principal:
    """Who a request acts for."""

    tenant: str
    admin: bool = False


def hash_key(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def check_tenant(tenant: str) -> str:
    if not TENANT_PATTERN.match(tenant):
        raise ValueError(f"tenant {tenant!r} must match {TENANT_PATTERN.pattern}")
    return tenant


def parse_env_keys(text: str) -> dict[str, Principal]:
    """``tenant:sha256hex[:admin]`` entries, comma separated, by hash."""
    keys = {}
    for entry in filter(None, (e.strip() for e in text.split(","))):
        parts = entry.split(":")
        if len(parts) not in (2, 3) or not HASH_PATTERN.match(parts[1]) or parts[2:] not in ([], ["admin"]):
            raise ValueError(f"GD_API_KEYS entry {entry!r} is not tenant:sha256hex or tenant:sha256hex:admin")
        keys[parts[1]] = Principal(tenant=check_tenant(parts[0]), admin=parts[2:] == ["admin"])
    return keys


class KeyRegistry:
    """Resolves bearer tokens to principals: configured keys first, then Redis."""

    def __init__(self, client: redis.Redis, settings: Settings) -> None:
        self.r = client
        self.key = f"{settings.key_prefix}apikeys"
        self.configured = parse_env_keys(settings.api_keys)
        if settings.dev_api_key:
            self.configured[hash_key(settings.dev_api_key)] = Principal(tenant=DEV_TENANT, admin=True)

    def lookup_configured(self, token: str) -> Principal | None:
        """The principal of a configured key (no I/O: the gateway calls it on its event loop)."""
        digest = hash_key(token)
        # Constant-time comparison against configured keys; Redis is looked up by hash.
        for known, principal in self.configured.items():
            if hmac.compare_digest(known, digest):
                return principal
        return None

    def lookup(self, token: str) -> Principal | None:
        principal = self.lookup_configured(token)
        if principal is not None:
            return principal
        stored = self.r.hget(self.key, hash_key(token))
        if stored is None:
            return None
        data = json.loads(stored)
        return Principal(tenant=data["tenant"], admin=bool(data.get("admin")))

    def add(self, tenant: str, admin: bool = False) -> str:
        """A new random token for ``tenant``; only its hash is kept."""
        token = "gd_" + secrets.token_urlsafe(32)
        self.r.hset(self.key, hash_key(token), json.dumps({"tenant": check_tenant(tenant), "admin": admin}))
        return token

    def revoke(self, hash_prefix: str) -> int:
        """Remove the stored keys whose hash starts with ``hash_prefix`` (at least 8 hex)."""
        if len(hash_prefix) < 8:
            raise ValueError("give at least 8 characters of the key's hash")
        doomed = [h for h in self.r.hkeys(self.key) if as_text(h).startswith(hash_prefix)]
        return self.r.hdel(self.key, *doomed) if doomed else 0

    def stored(self) -> dict[str, Principal]:
        return {as_text(h): Principal(**json.loads(v)) for h, v in self.r.hgetall(self.key).items()}


def running_stack(settings: Settings, var: Path = ROOT / "var") -> Settings:
    """The settings, pointed at the embedded Valkey of a running ``make run`` when no Redis is
    configured (its port is chosen at start and kept in ``var/redis-url``)."""
    path = var / REDIS_URL_FILE
    if os.environ.get("GD_REDIS_URL") or os.environ.get("REDIS_URL") or not path.exists():
        return settings
    url = path.read_text().strip()
    print(f"using the Valkey of make run at {url} ({path})", file=sys.stderr)
    return settings.model_copy(update={"redis_url": url})


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m services.gateway.apikeys", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    add = sub.add_parser("add", help="create a key for a tenant and print it")
    add.add_argument("--tenant", required=True)
    add.add_argument("--admin", action="store_true", help="the key sees every tenant's jobs")
    sub.add_parser("list", help="list stored keys (hashes only)")
    revoke = sub.add_parser("revoke", help="remove stored keys by hash prefix")
    revoke.add_argument("hash_prefix")
    hash_cmd = sub.add_parser("hash", help="print the SHA-256 of a token, for GD_API_KEYS")
    hash_cmd.add_argument("token")
    secret = sub.add_parser("webhook-secret", help="print the tenant's webhook signing secret (whsec_...)")
    secret.add_argument("--tenant", required=True)
    secret.add_argument("--rotate", action="store_true", help="replace it with a new one first")
    args = parser.parse_args(argv)
    if args.command == "hash":
        print(hash_key(args.token))
        return
    settings = running_stack(get_settings())
    if args.command == "webhook-secret":
        secrets_store = SecretStore(redis_client(settings), settings.key_prefix)
        tenant = check_tenant(args.tenant)
        print(secrets_store.rotate(tenant).current if args.rotate else secrets_store.get(tenant))
        return
    registry = KeyRegistry(redis_client(settings), settings)
    if args.command == "add":
        print(registry.add(args.tenant, args.admin))
    elif args.command == "list":
        for digest, principal in sorted(registry.stored().items(), key=lambda kv: kv[1].tenant):
            print(f"{digest[:16]}  {principal.tenant}{'  admin' if principal.admin else ''}")
    else:
        removed = registry.revoke(args.hash_prefix)
        print(f"revoked {removed} key(s)")
        if not removed:
            sys.exit(1)


if __name__ == "__main__":
    main()
