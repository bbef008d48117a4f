"""DNS pinning: a delivery connects to an address that the SSRF guard checked, never to a later
DNS answer, and keeps the host name in the Host header, the TLS server name and the certificate
check. Real HTTP(S) on 127.0.0.1; host names under .test (which no DNS resolves) are answered
by a resolver of the test's own."""

import shutil
import ssl
import subprocess
import uuid
from pathlib import Path

import pytest
import redis

from api_schemas.jobs import JobStatus
from services.settings import Settings
from services.store.jobs import JobStore
from services.webhooks.addresses import UnresolvedTarget
from services.webhooks.delivery import Webhooks
from tests.support.receiver import Receiver

HOST = "hooks.example.test"


class Zone:
    """A resolver with the answers of ``records``; with ``later``, every answer after the first
    is ``later`` (a rebinding). Records each lookup."""

    def __init__(self, records: dict[str, list[str]], later: list[str] | None = None) -> None:
        self.records, self.later = records, later
        self.lookups: list[str] = []

    def __call__(self, host: str, port: int) -> list[str]:
        if host not in self.records:
            raise UnresolvedTarget(f"{host} does not resolve")
        answer = self.records[host] if not self.lookups or self.later is None else self.later
        self.lookups.append(host)
        return answer


def deliver(valkey, url: str, zone: Zone, verify: ssl.SSLContext | bool = True) -> tuple[str, dict]:
    """One delivery attempt of a failed job's event to ``url``: the state and the attempt."""
    settings = Settings(
        redis_url=valkey.url(),
        environment="test",
        key_prefix=f"t{uuid.uuid4().hex[:8]}:",
        webhook_allow_networks="127.0.0.0/8",
        webhook_timeout_s=5,
    )
    client = redis.Redis.from_url(valkey.url())
    hooks = Webhooks(settings, client, JobStore(client, settings.key_prefix, 3600), resolve=zone, verify=verify)
    record = hooks.jobs.create(hooks.jobs.new_record("acme", "tshirt", webhook_url=url))
    hooks.jobs.finish(record.id, JobStatus.failed, error={"code": "model-missing", "detail": "no model"})
    assert hooks.schedule(record.id)
    state = hooks.deliver(record.id)
    return state, hooks.jobs.get(record.id).webhook.attempts[-1]


def test_the_checked_address_is_called_even_if_the_name_rebinds(valkey):
    zone = Zone({HOST: ["127.0.0.1"]}, later=["169.254.169.254"])  # then: the metadata service
    with Receiver() as receiver:
        state, attempt = deliver(valkey, receiver.url(host=HOST), zone)
    assert (state, attempt.status_code) == ("delivered", 200), attempt
    assert zone.lookups == [HOST]  # one lookup, by the guard; the connection made none
    (request,) = receiver.requests
    assert request.headers["host"] == f"{HOST}:{receiver.port}" and request.path == "/hook"


def test_the_next_checked_address_is_tried(valkey):
    with Receiver() as receiver:  # listens on 127.0.0.1 only: 127.0.0.2 refuses the connection
        state, attempt = deliver(valkey, receiver.url(host=HOST), Zone({HOST: ["127.0.0.2", "127.0.0.1"]}))
    assert state == "delivered" and len(receiver.requests) == 1


def test_a_name_with_one_unchecked_address_is_never_called(valkey):
    with Receiver() as receiver:
        state, attempt = deliver(valkey, receiver.url(host=HOST), Zone({HOST: ["127.0.0.1", "10.0.0.7"]}))
    assert state == "failed" and "10.0.0.7, which is not a public address" in attempt.error
    assert receiver.requests == []


def certificate(folder: Path, name: str) -> ssl.SSLContext:
    """A server context with a fresh self-signed certificate for ``name`` (openssl)."""
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed: no certificate for the TLS receiver")
    cert, key = folder / f"{name}.pem", folder / f"{name}.key"
    subprocess.run(
        [
            "openssl",
            "req",
            "-x509",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
            "-nodes",
            "-days",
            "1",
            "-subj",
            f"/CN={name}",
            "-addext",
            f"subjectAltName=DNS:{name}",
            "-keyout",
            str(key),
            "-out",
            str(cert),
        ],
        check=True,
        capture_output=True,
        timeout=30,
    )
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    context.load_cert_chain(cert, key)
    return context


def trusting(folder: Path, name: str) -> ssl.SSLContext:
    """A client context that trusts only the certificate made for ``name``."""
    return ssl.create_default_context(cafile=str(folder / f"{name}.pem"))


def test_tls_keeps_the_host_name_for_sni_and_the_certificate(valkey, tmp_path):
    with Receiver(tls=certificate(tmp_path, HOST)) as receiver:
        state, attempt = deliver(
            valkey, receiver.url(host=HOST), Zone({HOST: ["127.0.0.1"]}), verify=trusting(tmp_path, HOST)
        )
    assert (state, attempt.status_code) == ("delivered", 200), attempt
    assert receiver.server_names == [HOST]
    assert receiver.requests[0].headers["host"] == f"{HOST}:{receiver.port}"


def test_a_certificate_for_another_name_is_refused(valkey, tmp_path):
    other = "other.example.test"
    with Receiver(tls=certificate(tmp_path, other)) as receiver:
        state, attempt = deliver(
            valkey, receiver.url(host=HOST), Zone({HOST: ["127.0.0.1"]}), verify=trusting(tmp_path, other)
        )
    assert state == "pending" and "CERTIFICATE_VERIFY_FAILED" in attempt.error, attempt
    assert receiver.server_names == [HOST] and receiver.requests == []
