"""``make chaos``: jobs from several tenants through the ``make run`` stack while a driver breaks it.

The stack (embedded Valkey, the digitize and webhooks workers, the gateway) runs with its
launcher's supervision, which starts a dead child again. Clients of ``--tenants`` tenants submit
``--jobs`` jobs with an ``Idempotency-Key`` each, retrying a 5xx or a broken connection with the
same key; every job names a webhook receiver, half of them hostile (500s, an answer trickled a
byte at a time, a 400 MB body). Meanwhile the driver applies ``--faults`` faults, one every
``--interval`` seconds, in turn: SIGKILL to a digitize pool process, to the digitize worker's
main process, to Valkey, to the gateway; SIGSTOP of Valkey for 3 s.

The accounting at the end, once every accepted job has ended or ``--timeout`` has passed:
``lost`` (accepted, and missing or not ended), ``phantom`` (a tenant's job that no accepted
submission names), ``duplicated`` (one key answered with two job ids), the 5xx answers, how
every job ended (status and error code), webhook attempts (every ended job with a receiver has
at least one recorded; none longer than the deadline). Writes ``reports/chaos.json``; the
stack's logs stay in ``build/chaos/``.

Usage: ``python -m services.benchmarks.chaos [--jobs 200] [--tenants 3] [--faults 10] [--interval 6]``
"""

import argparse
import json
import os
import random
import shutil
import signal
import socket
import threading
import time
import uuid
from collections import Counter
from pathlib import Path

import httpx

from services.benchmarks.service import PHOTO, service
from services.gateway.apikeys import KeyRegistry
from services.run import Stack
from services.settings import ROOT, Settings
from services.store.connection import redis_client

ENDED = {"succeeded", "failed", "canceled"}
FAULTS = ("pool", "worker", "valkey", "freeze", "gateway")


class Endpoint:
    """A webhook receiver on 127.0.0.1 that answers every request the same way, by ``mode``:
    ``ok`` (204), ``fail`` (500), ``trickle`` (a status line, then a byte every 2 s for a minute),
    ``huge`` (200 announcing a 400 MB body, sent slowly)."""

    def __init__(self, mode: str) -> None:
        self.mode = mode
        self.sock = socket.create_server(("127.0.0.1", 0))
        threading.Thread(target=self._serve, daemon=True).start()

    def url(self) -> str:
        return f"http://127.0.0.1:{self.sock.getsockname()[1]}/{self.mode}"

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            threading.Thread(target=self._answer, args=(conn,), daemon=True).start()

    def _answer(self, conn: socket.socket) -> None:
        with conn:
            try:
                conn.settimeout(10)
                conn.recv(1 << 20)
                if self.mode == "ok":
                    conn.sendall(b"HTTP/1.1 204 No Content\r\n\r\n")
                elif self.mode == "fail":
                    conn.sendall(b"HTTP/1.1 500 Internal Server Error\r\ncontent-length: 0\r\n\r\n")
                elif self.mode == "trickle":
                    conn.sendall(b"HTTP/1.1 200 OK\r\n")
                    for _ in range(30):
                        time.sleep(2)
                        conn.sendall(b"X")
                else:
                    conn.sendall(b"HTTP/1.1 200 OK\r\ncontent-length: 400000000\r\n\r\n")
                    for _ in range(100):
                        conn.sendall(b"x" * 65536)
                        time.sleep(0.1)
            except OSError:  # the deliverer hung up, as it should
                pass

    def close(self) -> None:
        self.sock.close()


def child_pid(stack: Stack, name: str) -> int | None:
    child = next((c for c in stack.children if c.name == name), None)
    return child.proc.pid if child is not None and child.proc is not None else None


def pool_pids(worker_pid: int) -> list[int]:
    """The children of a Celery worker's main process (its pool)."""
    out = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            fields = (proc / "stat").read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError):
            continue
        if int(fields[1]) == worker_pid:
            out.append(int(proc.name))
    return out


def apply_fault(stack: Stack, fault: str) -> str:
    """One fault; what was done, for the log."""
    worker = child_pid(stack, "worker")
    if fault == "pool" and worker:
        pool = pool_pids(worker)
        if pool:
            os.kill(random.choice(pool), signal.SIGKILL)
            return "killed a digitize pool process"
    if fault in ("pool", "worker") and worker:
        os.kill(worker, signal.SIGKILL)
        return "killed the digitize worker's main process"
    valkey = child_pid(stack, "valkey")
    if fault == "valkey" and valkey:
        os.kill(valkey, signal.SIGKILL)
        return "killed Valkey"
    if fault == "freeze" and valkey:
        os.kill(valkey, signal.SIGSTOP)
        time.sleep(3)
        os.kill(valkey, signal.SIGCONT)
        return "froze Valkey for 3 s"
    gateway = child_pid(stack, "gateway")
    if fault == "gateway" and gateway:
        os.kill(gateway, signal.SIGKILL)
        return "killed the gateway"
    return f"{fault}: nothing to break"


class Submissions:
    """What the clients sent and what each key was answered."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.ids: dict[str, set[str]] = {}  # idempotency key -> job ids answered
        self.tenant_of: dict[str, str] = {}
        self.statuses: Counter = Counter()
        self.refused: Counter = Counter()

    def submit(self, base: str, token: str, tenant: str, hook: str, deadline: float) -> None:
        key = uuid.uuid4().hex
        photo = PHOTO.read_bytes()
        while time.monotonic() < deadline:
            try:
                answer = httpx.post(
                    f"{base}/v1/jobs",
                    headers={"Authorization": f"Bearer {token}", "Idempotency-Key": key},
                    files={"image": ("photo.jpg", photo, "image/jpeg")},
                    data={"garment": "auto", "webhook_url": hook},
                    timeout=30,
                )
            except httpx.TransportError:
                with self.lock:
                    self.statuses["connection-error"] += 1
                time.sleep(0.5)
                continue
            with self.lock:
                self.statuses[answer.status_code] += 1
            if answer.status_code in (200, 202):
                with self.lock:
                    self.ids.setdefault(key, set()).add(answer.json()["id"])
                    self.tenant_of[key] = tenant
                return
            if answer.status_code < 500 and answer.status_code not in (409, 429):
                with self.lock:
                    self.refused[answer.json().get("type", "?")] += 1
                return
            time.sleep(float(answer.headers.get("Retry-After", "1")))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--jobs", type=int, default=200)
    parser.add_argument("--tenants", type=int, default=3)
    parser.add_argument("--faults", type=int, default=10)
    parser.add_argument("--interval", type=float, default=6.0)
    parser.add_argument("--timeout", type=float, default=900.0, help="for every accepted job to end")
    args = parser.parse_args()
    # Two of three receivers behave; the others fail, trickle or send a huge answer.
    receivers = [Endpoint(mode) for mode in ("ok", "ok", "fail", "ok", "trickle", "huge")]
    hooks = [r.url() for r in receivers]
    root = ROOT / "build" / "chaos"  # the stack's state and logs, kept to read after a run
    shutil.rmtree(root, ignore_errors=True)
    root.mkdir(parents=True)
    with service(root, concurrency=1) as stack:
        settings = Settings(redis_url=stack.redis_url, environment="development")
        registry = KeyRegistry(redis_client(settings), settings)
        tokens = {f"chaos{k}": registry.add(f"chaos{k}") for k in range(args.tenants)}
        supervisor = threading.Thread(target=stack.supervise, daemon=True)
        supervisor.start()
        done = Submissions()
        deadline = time.monotonic() + args.timeout
        clients = [
            threading.Thread(
                target=done.submit,
                args=(stack.base_url, tokens[t], t, hooks[i % len(hooks)], deadline),
                daemon=True,
            )
            for i, t in enumerate(list(tokens) * (args.jobs // args.tenants + 1))
        ][: args.jobs]
        started = time.monotonic()
        faults = []
        # Submissions spread over the faults' period, so that faults hit the intake too.
        spacing = max(0.05, args.faults * args.interval / max(len(clients), 1))
        for client in clients:
            client.start()
            time.sleep(spacing)
            if len(faults) < args.faults and time.monotonic() - started > (len(faults) + 1) * args.interval:
                faults.append(apply_fault(stack, FAULTS[len(faults) % len(FAULTS)]))
        while len(faults) < args.faults:
            time.sleep(args.interval)
            faults.append(apply_fault(stack, FAULTS[len(faults) % len(FAULTS)]))
        for client in clients:
            client.join(max(0.0, deadline - time.monotonic()))
        report = account(stack, tokens, done, deadline, settings)
        report |= {"jobs": args.jobs, "faults": faults, "seconds": round(time.monotonic() - started, 1)}
        stack.stopping = True
    for receiver in receivers:
        receiver.close()
    out = ROOT / "reports" / "chaos.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(report, indent=1, default=str) + "\n")
    print(json.dumps({k: v for k, v in report.items() if k != "faults"}, indent=1, default=str))
    print(f"wrote {out}")


def account(stack: Stack, tokens: dict[str, str], done: Submissions, deadline: float, settings: Settings) -> dict:
    """Wait for the accepted jobs to end and their webhooks to be tried, then count what the
    module's docstring lists."""
    accepted = {job_id for ids in done.ids.values() for job_id in ids}
    records: dict[str, dict] = {}
    while time.monotonic() < deadline:
        for token in tokens.values():
            cursor = None
            while True:
                try:
                    page = httpx.get(
                        f"{stack.base_url}/v1/jobs",
                        params={"limit": 100, **({"cursor": cursor} if cursor else {})},
                        headers={"Authorization": f"Bearer {token}"},
                        timeout=10,
                    ).json()
                except (httpx.TransportError, ValueError):
                    break
                records |= {job["id"]: job for job in page.get("items", [])}
                cursor = page.get("next_cursor")
                if not cursor:
                    break
        ended_all = all(records.get(j, {}).get("status") in ENDED for j in accepted)
        # A webhook's first attempt may wait behind trickling receivers, or for the scheduler
        # after its queueing failed during a fault: wait for it too.
        attempted = all((records[j].get("webhook") or {}).get("attempts") for j in accepted if j in records)
        if ended_all and attempted:
            break
        time.sleep(2)
    ended = [records[j] for j in accepted if records.get(j, {}).get("status") in ENDED]
    attempts = [a for job in ended if job.get("webhook") for a in job["webhook"]["attempts"]]
    return {
        "accepted": len(accepted),
        "lost": len(accepted) - len(ended),
        "phantom": len(set(records) - accepted),
        "duplicated": sum(len(ids) > 1 for ids in done.ids.values()),
        "answers": dict(done.statuses),
        "answers_5xx": sum(n for code, n in done.statuses.items() if isinstance(code, int) and code >= 500),
        "refused": dict(done.refused),
        "ended": dict(Counter(f"{j['status']}:{(j.get('error') or {}).get('code', '')}" for j in ended)),
        "webhooks_without_attempt": sum(1 for j in ended if not (j.get("webhook") or {}).get("attempts")),
        "webhook_attempts": len(attempts),
        "webhook_attempt_max_ms": max((a["duration_ms"] for a in attempts), default=0.0),
        "webhook_deadline_s": settings.webhook_deadline_s,
    }


if __name__ == "__main__":
    main()
