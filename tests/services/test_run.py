"""``make run``'s launcher as a user meets it: a real subprocess that starts Valkey, the workers
and the gateway, answers, starts a crashed child again, and leaves nothing behind on Ctrl-C or
when a child fails at start-up."""

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

from services.gateway.apikeys import KeyRegistry, running_stack
from services.settings import Settings
from services.store.connection import redis_client
from tests.support.processes import ROOT, free_port, wait_until


def launcher_env() -> dict[str, str]:
    """No configured Redis (so Valkey is embedded) and no model (so the worker starts fast)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("GD_") and k != "REDIS_URL"}
    return env | {"GD_LANDMARK_MODEL": "/nonexistent/landmarks.onnx", "PYTHONUNBUFFERED": "1"}


def start(tmp_path: Path, port: int) -> tuple[subprocess.Popen, Path]:
    log = tmp_path / "run.log"
    with log.open("wb") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "services.run", "--port", str(port), "--var", str(tmp_path / "var")],
            cwd=ROOT,
            env=launcher_env(),
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    return proc, log


def leftovers(var: Path) -> list[int]:
    """Live processes started by the launcher: every child's environment names ``var``."""
    marker = f"GD_STORAGE_DIR={var / 'artifacts'}".encode()
    found = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            if (
                marker in (proc / "environ").read_bytes().split(b"\0")
                and (proc / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
            ):
                found.append(int(proc.name))
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
    return found


def test_run_serves_and_stops_everything_on_ctrl_c(tmp_path):
    port = free_port()
    proc, log = start(tmp_path, port)
    try:
        wait_until(
            lambda: proc.poll() is not None or "Ctrl-C stops everything." in log.read_text(),
            90,
            "the launcher's banner",
        )
        assert proc.poll() is None, log.read_text()
        text = log.read_text()
        key = (tmp_path / "var" / "dev-api-key").read_text().strip()
        assert key in text and f"http://127.0.0.1:{port}/admin" in text
        base = f"http://127.0.0.1:{port}"
        assert httpx.get(base + "/healthz").status_code == 200
        assert httpx.get(base + "/readyz").status_code == 200
        assert httpx.get(base + "/v1/jobs", headers={"Authorization": f"Bearer {key}"}).status_code == 200
        assert len(leftovers(tmp_path / "var")) >= 5  # valkey, the workers and a pool, the gateway
        # the admin commands find the embedded Valkey: a tenant key made there is served at once
        settings = running_stack(Settings(environment="test"), tmp_path / "var")
        token = KeyRegistry(redis_client(settings), settings).add("globex")
        assert httpx.get(base + "/v1/jobs", headers={"Authorization": f"Bearer {token}"}).status_code == 200
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60) == 0, log.read_text()
        assert leftovers(tmp_path / "var") == [], log.read_text()
        assert not (tmp_path / "var" / "redis-url").exists()
        assert "Stopped." in log.read_text()
        assert (tmp_path / "var" / "valkey" / "dump.rdb").exists()  # Valkey saved on its way out
    finally:
        if proc.poll() is None:
            proc.kill()


def test_crashed_children_are_started_again_and_valkey_keeps_what_it_acknowledged(tmp_path):
    """Valkey killed with SIGKILL: the launcher starts it again on its port and what was written
    a second before is there (an append-only file, not only the minute's snapshot); the
    digitize worker's main process killed: started again, and the service answers throughout."""
    import redis

    proc, log = start(tmp_path, free_port())
    try:
        wait_until(lambda: proc.poll() is not None or "Ctrl-C stops everything." in log.read_text(), 90, "the banner")
        assert proc.poll() is None, log.read_text()
        url = re.search(r"redis://127\.0\.0\.1:\d+/0", log.read_text()).group(0)
        client = redis.Redis.from_url(url)
        client.set("gd-durability-probe", "kept")
        time.sleep(1.5)  # appendfsync everysec
        os.kill(int(client.info("server")["process_id"]), signal.SIGKILL)
        wait_until(lambda: "the valkey exited with status" in log.read_text(), 10, "the launcher's notice")

        def probe() -> bytes | None:
            try:
                return redis.Redis.from_url(url, socket_connect_timeout=0.5).get("gd-durability-probe")
            except redis.ConnectionError:
                return None

        wait_until(lambda: probe() is not None, 30, "Valkey started again")
        assert probe() == b"kept" and proc.poll() is None
        worker = next(
            p for p in leftovers(tmp_path / "var") if b"-Q\0digitize" in Path(f"/proc/{p}/cmdline").read_bytes()
        )
        os.kill(worker, signal.SIGKILL)
        wait_until(lambda: "the worker exited with status" in log.read_text(), 10, "the launcher's notice")
        wait_until(
            lambda: any(
                b"-Q\0digitize" in Path(f"/proc/{p}/cmdline").read_bytes() and p != worker
                for p in leftovers(tmp_path / "var")
            ),
            30,
            "a new digitize worker",
        )
        base = re.search(r"API:\s+(http://127\.0\.0\.1:\d+)", log.read_text()).group(1)
        wait_until(lambda: httpx.get(base + "/readyz").status_code == 200, 30, "the gateway ready again")
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60) == 0, log.read_text()
        assert leftovers(tmp_path / "var") == []
    finally:
        if proc.poll() is None:
            proc.kill()


def test_run_exits_non_zero_when_a_child_dies_at_start_up(tmp_path):
    with socket.socket() as taken:  # the gateway's port is in use: uvicorn exits at once
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        proc, log = start(tmp_path, taken.getsockname()[1])
        try:
            assert proc.wait(90) == 1
        finally:
            if proc.poll() is None:
                proc.kill()
    text = log.read_text()
    assert re.search(r"make run: the gateway exited with status [1-9]\d* while the service was starting", text), text
    assert "Garment digitizer is running." not in text
    assert leftovers(tmp_path / "var") == []


def test_the_worker_processes_share_the_cores_for_their_model_threads(tmp_path):
    from services.run import Options, Stack

    cores = os.cpu_count() or 1
    environ = {"GD_DEV_API_KEY": "k"}
    for concurrency in (1, 2, cores + 1):
        stack = Stack(Options(var=tmp_path, concurrency=concurrency), environ=dict(environ))
        assert stack.env["GD_MODEL_THREADS"] == str(max(1, cores // concurrency))
    assert Stack(Options(var=tmp_path), environ=environ | {"GD_MODEL_THREADS": "3"}).env["GD_MODEL_THREADS"] == "3"
