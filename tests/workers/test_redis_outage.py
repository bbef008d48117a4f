"""The Valkey server of a running service crashes (SIGKILL) and comes back on the same port,
or freezes (SIGSTOP) and thaws: a restart within the gateway's wait is not seen by clients; a
longer outage gets 503 problems after that wait (a freeze after the command timeout), and the
gateway and the worker recover by themselves. Valkey keeps an append-only file written at
every command, so job records and queued messages survive the crash. The real pipeline runs
(the landmark model is needed, as for the end-to-end tests)."""

import os
import signal
import threading
import time
from datetime import datetime
from pathlib import Path

import httpx
import pytest

from services.factory.synth.dataset import sample_paths
from tests.support.processes import ROOT, wait_for_status, wait_until

MODEL = Path(os.environ.get("GD_LANDMARK_MODEL") or ROOT / "models" / "landmarks.onnx")
pytestmark = pytest.mark.skipif(
    not MODEL.exists(), reason=f"the landmark model {MODEL} does not exist yet (make train-landmarks writes it)"
)
PROBLEM = "application/problem+json"
ENDED = {"succeeded", "failed", "canceled"}
REDIS_TIMEOUT_S = 1.0  # the gateway's wait for a frozen server's answer
STORE_WAIT_S = 2.0  # and for a server that refuses connections to come back


@pytest.fixture(scope="module")
def stack(stack_factory):
    return stack_factory(
        persistent=True,
        GD_LANDMARK_MODEL=str(MODEL),
        GD_REDIS_TIMEOUT_S=str(REDIS_TIMEOUT_S),
        GD_GATEWAY_STORE_WAIT_S=str(STORE_WAIT_S),
    )


@pytest.fixture(scope="module")
def photo(photos) -> bytes:
    return sample_paths(photos.dir, photos.records[0].index)["image"].read_bytes()


def submit(client: httpx.Client, photo: bytes) -> str:
    response = client.post("/v1/jobs", files={"image": ("photo.jpg", photo, "image/jpeg")})
    assert response.status_code == 202, response.text
    return response.json()["id"]


def assert_unavailable(client: httpx.Client, photo: bytes, job_id: str, within_s: float) -> None:
    """Every request that needs Redis gets a 503 problem with Retry-After within ``within_s``
    (each waits for the store first); the liveness probe still answers."""
    requests = {
        ("GET", "/readyz"): "not-ready",
        ("GET", f"/v1/jobs/{job_id}"): "store-unavailable",
        ("GET", "/v1/jobs"): "store-unavailable",
        ("POST", f"/v1/jobs/{job_id}/cancel"): "store-unavailable",
        ("GET", "/metrics"): "store-unavailable",
        ("POST", "/v1/jobs"): "store-unavailable",
    }
    for (method, path), kind in requests.items():
        files = {"image": ("photo.jpg", photo, "image/jpeg")} if path == "/v1/jobs" and method == "POST" else None
        started = time.monotonic()
        response = client.request(method, path, files=files)
        took = time.monotonic() - started
        assert response.status_code == 503, (method, path, response.text)
        assert response.headers["content-type"] == PROBLEM and response.headers["retry-after"] == "5"
        assert response.json()["type"] == f"urn:garment-digitizer:problem:{kind}", (method, path)
        assert took < within_s, f"{method} {path} took {took:.1f} s"
    assert client.get("/healthz").status_code == 200


def test_a_crash_of_redis_loses_no_job_and_the_service_recovers(stack, photo):
    with stack.gateway.client() as client:
        finished = submit(client, photo)
        assert wait_for_status(client, finished, ENDED, timeout=120)["status"] == "succeeded"
        running, queued = submit(client, photo), submit(client, photo)  # one worker process: the second waits
        wait_for_status(client, running, {"running"}, timeout=60)
        stack.valkey.kill()
        crashed_at = datetime.now().astimezone()
        assert_unavailable(client, photo, queued, within_s=STORE_WAIT_S + 1.5)
        assert client.get("/readyz").json()["detail"].startswith("redis: ")

        stack.valkey.start()  # the same port and folder: the append-only file is read back
        wait_until(lambda: client.get("/readyz").status_code == 200, 15, "the gateway to be ready again")
        kept = client.get(f"/v1/jobs/{finished}").json()
        assert kept["status"] == "succeeded"
        assert client.get(f"/v1/jobs/{finished}/artifacts/garment.glb").content[:4] == b"glTF"
        # The job that was running went on once Redis was back, in the same attempt; the one
        # that was queued was still in the queue; a new one is consumed.
        resumed = wait_for_status(client, running, ENDED, timeout=120)
        assert resumed["status"] == "succeeded" and resumed["attempts"] == 1, resumed["error"]
        assert datetime.fromisoformat(resumed["finished_at"]) > crashed_at
        later = wait_for_status(client, queued, ENDED, timeout=120)
        assert later["status"] == "succeeded" and later["attempts"] == 1, later["error"]
        after = wait_for_status(client, submit(client, photo), ENDED, timeout=120)
        assert after["status"] == "succeeded", after["error"]
    assert "Connection to broker lost" in stack.worker.output()
    assert stack.worker.running()


def test_a_restart_of_redis_within_the_gateways_wait_is_not_seen_by_clients(stack, photo):
    with stack.gateway.client() as client:
        done = submit(client, photo)
        assert wait_for_status(client, done, ENDED, timeout=120)["status"] == "succeeded"
        stack.valkey.kill()
        restart = threading.Timer(0.5, stack.valkey.start)
        restart.start()
        try:
            job = submit(client, photo)  # waits for the store instead of answering 503
            assert client.get(f"/v1/jobs/{done}").json()["status"] == "succeeded"
        finally:
            restart.join()
        assert wait_for_status(client, job, ENDED, timeout=120)["status"] == "succeeded"


def test_a_frozen_redis_gets_503s_after_the_timeout_not_a_hang(stack, photo):
    with stack.gateway.client() as client:
        job = submit(client, photo)
        assert wait_for_status(client, job, ENDED, timeout=120)["status"] == "succeeded"
        os.kill(stack.valkey.pid, signal.SIGSTOP)
        try:
            assert_unavailable(client, photo, job, within_s=REDIS_TIMEOUT_S + 1.5)
        finally:
            os.kill(stack.valkey.pid, signal.SIGCONT)
        wait_until(lambda: client.get("/readyz").status_code == 200, 15, "the gateway to be ready again")
        after = wait_for_status(client, submit(client, photo), ENDED, timeout=120)
    assert after["status"] == "succeeded", after["error"]
