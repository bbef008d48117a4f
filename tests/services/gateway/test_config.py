"""Settings, API keys (environment and command line) and the gateway's imports."""

import json
import subprocess
import sys

import pytest
from pydantic import ValidationError

from services.gateway.apikeys import KeyRegistry, Principal, hash_key, parse_env_keys
from services.settings import Settings
from services.store.connection import redis_client
from tests.support.processes import ROOT, service_env


def test_settings_defaults_and_rules(monkeypatch):
    for name in ("GD_REDIS_URL", "REDIS_URL", "GD_ENVIRONMENT", "GD_DEV_API_KEY"):
        monkeypatch.delenv(name, raising=False)
    settings = Settings()
    assert settings.environment == "development" and settings.max_body_bytes == 20 * 1024 * 1024
    assert settings.idempotency_ttl_s >= 24 * 3600 and settings.visibility_timeout_s > settings.task_time_limit_s
    assert settings.storage_dir == ROOT / "var" / "artifacts"
    monkeypatch.setenv("REDIS_URL", "redis://cache:6379/2")
    assert Settings().redis_url == "redis://cache:6379/2" and Settings().broker == "redis://cache:6379/2"
    with pytest.raises(ValidationError, match="only allowed with GD_ENVIRONMENT=development"):
        Settings(environment="production", dev_api_key="secret")
    with pytest.raises(ValidationError, match="must exceed GD_TASK_TIME_LIMIT_S"):
        Settings(visibility_timeout_s=100, task_time_limit_s=200, task_soft_time_limit_s=150)
    with pytest.raises(ValidationError, match="greater than or equal to 86400"):
        Settings(idempotency_ttl_s=3600)
    assert Settings(public_url="https://api.example.com/garments").public_url == "https://api.example.com/garments"
    for bad in ("api.example.com", "https://api.example.com/", "https://api.example.com?x=1", "ftp://a"):
        with pytest.raises(ValidationError, match="public_url"):
            Settings(public_url=bad)


def test_env_keys():
    digest = hash_key("s3cret")
    assert parse_env_keys(f"acme:{digest}, ops:{'0' * 64}:admin") == {
        digest: Principal("acme"),
        "0" * 64: Principal("ops", admin=True),
    }
    for bad in ("acme", f"acme:{digest}:root", "acme:notahash", f"Bad Tenant:{digest}"):
        with pytest.raises(ValueError):
            parse_env_keys(bad)


def test_key_command_line(settings):
    env = service_env(settings.redis_url, settings.storage_dir)

    def cli(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "services.gateway.apikeys", *args],
            env=env,
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )

    token = cli("add", "--tenant", "cli-tenant").stdout.strip()
    assert token.startswith("gd_")
    registry = KeyRegistry(redis_client(settings), settings)
    assert registry.lookup(token) == Principal("cli-tenant")
    stored = redis_client(settings).hget(f"{settings.key_prefix}apikeys", hash_key(token))
    assert json.loads(stored) == {"tenant": "cli-tenant", "admin": False} and token.encode() not in stored
    assert hash_key(token)[:16] in cli("list").stdout
    assert cli("revoke", hash_key(token)[:12]).stdout.strip() == "revoked 1 key(s)"
    assert registry.lookup(token) is None
    assert cli("hash", "abc").stdout.strip() == hash_key("abc")
    secret = cli("webhook-secret", "--tenant", "cli-tenant").stdout.strip()
    assert secret.startswith("whsec_") and cli("webhook-secret", "--tenant", "cli-tenant").stdout.strip() == secret
    assert cli("webhook-secret", "--tenant", "cli-tenant", "--rotate").stdout.strip() not in ("", secret)


def test_gateway_imports_no_pipeline(settings):
    """The gateway (app and task queueing) loads no pipeline, numpy, OpenCV, ONNX Runtime or
    torch, and no module that builds a Celery app at import time (it queues tasks by name)."""
    code = """
import sys
from services.gateway.app import create_app
app = create_app()
app.state.queue.enqueue("01ARZ3NDEKTSV4RRFFQ69G5FAV")
app.openapi()
banned = [m for m in sys.modules if m.split(".")[0] in ("onnxruntime", "torch", "numpy", "cv2")
          or m.startswith(("services.pipeline", "services.factory", "workers.tasks", "workers.digitize",
                           "workers.celery_app"))]
print(banned)
"""
    # The queued task lands in db 15 of the gateway tests' server, which no worker reads.
    env = service_env(settings.redis_url.rsplit("/", 1)[0] + "/15", settings.storage_dir)
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_development_key(settings):
    dev = Settings(redis_url=settings.redis_url, environment="development", dev_api_key="dev-key")
    assert KeyRegistry(redis_client(dev), dev).lookup("dev-key") == Principal("dev", admin=True)
    assert KeyRegistry(redis_client(settings), settings).lookup("dev-key") is None
