"""Service benchmarks: the whole stack of ``make run`` (Valkey, a Celery worker, one uvicorn
gateway process) started on loopback ports with its state in a temporary folder; prints a
table and writes ``reports/bench-service.json`` (keys it does not measure are kept).

- ``get_job``: ``GET /v1/jobs/{id}`` of a succeeded job from ``--connections`` keep-alive
  connections for ``--duration`` seconds (closed loop, after a 1 s warm-up): requests per
  second and latency percentiles. On a machine with at least two cores the gateway process
  gets core 0 to itself, the load generator (``services/benchmarks/load.py``) and Valkey share
  core 1; the CPU each used is reported (a gateway near 100 % and a client well below it say
  the gateway is what was measured). Targets: >= 800 req/s, p99 <= 25 ms.
- ``overhead``: per job, the time from the client sending ``POST /v1/jobs`` to the worker
  marking the job succeeded, minus the stage timings the worker records (decode, landmarks,
  transfer, inpaint, export, store): what the upload, the job store, the queue and the
  worker's bookkeeping add. Jobs run one after another; the first is a warm-up. Split into
  ``upload`` (POST sent -> record created), ``queue`` (created -> a worker started it) and
  ``worker`` (the rest). Target <= 150 ms (median).
- ``scaling``: ``--scaling-jobs`` jobs submitted at once to a worker with one pool process,
  then to one with two (after one warm-up job per process): jobs per second from the first
  submission to the last success, and the ratio. Target >= 1.8x, which needs a free core per
  process: on two cores the gateway, Valkey and anything else running compete with them.
- ``batch``: a ``--batch-items`` batch (``POST /v1/batches``) of the photo served by a file
  server on 127.0.0.1, with one worker process and then two: the time to accept the manifest
  (target <= 1 s), items per second from the POST to the last job's end, items not succeeded
  (target 0), and, against as many plain uploads run the same way on the same stack, the time
  a batch item adds per item (fetching its photo by URL, the lower priority's list).

``make bench`` runs the first three, ``make bench-batch`` the last.

Usage: ``python -m services.benchmarks.service [--only get_job,overhead,scaling,batch]
[--duration 10] [--connections 8] [--jobs 6] [--scaling-jobs 8] [--batch-items 200] [--photo PATH]``
"""

import argparse
import json
import os
import statistics
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import httpx

from services.benchmarks.cpus import all_cpus, cpu_seconds, pin
from services.benchmarks.load import run_load
from services.run import Options, Stack, free_port
from services.settings import ROOT

BENCHMARKS = ("get_job", "overhead", "scaling", "batch")
TARGETS = {
    "get_job_requests_per_s": 800,
    "get_job_p99_ms": 25,
    "overhead_median_ms": 150,
    "scaling_speedup": 1.8,
    "batch_accept_s": 1.0,
}
PHOTO = ROOT / "services" / "demo" / "photo.jpg"
OUT = ROOT / "reports" / "bench-service.json"
# Settings of the caller's environment that would point the stack elsewhere than its own
# Valkey and temporary folder.
NOT_INHERITED = (
    "GD_REDIS_URL",
    "REDIS_URL",
    "GD_BROKER_URL",
    "GD_STORAGE_DIR",
    "GD_S3_BUCKET",
    "GD_DEV_API_KEY",
    "GD_ENVIRONMENT",
)
ENDED = {"succeeded", "failed", "canceled"}


@contextmanager
def service(root: Path, concurrency: int) -> Iterator[Stack]:
    """The ``make run`` stack with ``concurrency`` worker processes, its state and logs in ``root``."""
    environ = {k: v for k, v in os.environ.items() if k not in NOT_INHERITED}
    environ["GD_ENVIRONMENT"] = "development"  # for the stack's own development key
    # One tenant submits every burst here: the per-tenant limits would measure themselves.
    environ |= {"GD_RATE_LIMIT_JOBS": "100000", "GD_MAX_QUEUED_JOBS": "100000"}
    options = Options(
        port=free_port(),
        var=root / f"var-c{concurrency}",
        concurrency=concurrency,
        log_dir=root / f"logs-c{concurrency}",
    )
    with Stack(options, environ) as stack:
        yield stack


def pids(stack: Stack) -> dict[str, int]:
    """The process id of each child: ``valkey``, ``worker``, ``gateway``."""
    return {child.name: child.proc.pid for child in stack.children if child.proc is not None}


def api(stack: Stack) -> httpx.Client:
    """An HTTP client of the stack's gateway with its development admin key."""
    return httpx.Client(base_url=stack.base_url, headers={"Authorization": f"Bearer {stack.api_key}"}, timeout=30)


def submit(client: httpx.Client, photo: bytes) -> str:
    """Queue a job for ``photo``; returns its id."""
    response = client.post("/v1/jobs", files={"image": ("photo.jpg", photo, "image/jpeg")}, data={"garment": "auto"})
    response.raise_for_status()
    return response.json()["id"]


def wait_succeeded(client: httpx.Client, job_id: str, timeout_s: float = 600, poll_s: float = 0.02) -> dict:
    """Poll until the job ends; raises unless it succeeded."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in ENDED:
            if job["status"] != "succeeded":
                raise RuntimeError(f"job {job_id} {job['status']}: {job['error']}")
            return job
        time.sleep(poll_s)
    raise TimeoutError(f"job {job_id} did not end within {timeout_s:g} s")


def ms(moment: str) -> float:
    """An API time as milliseconds since the epoch."""
    return datetime.fromisoformat(moment).timestamp() * 1e3


def stage_ms(job: dict) -> float:
    """The worker's stage timings of a job (``total`` is the sum of the pipeline's own)."""
    return sum(v for k, v in job["result"]["timings_ms"].items() if k != "total")


def bench_overhead(client: httpx.Client, photo: bytes, jobs: int) -> dict:
    """Medians over ``jobs`` jobs run one at a time (after a warm-up job) of the wall time, the
    stage timings and what the service adds to them, in milliseconds."""
    rows = []
    for _ in range(jobs + 1):
        sent = time.time() * 1e3
        job = wait_succeeded(client, submit(client, photo))
        finished, created, started = ms(job["finished_at"]), ms(job["created_at"]), ms(job["started_at"])
        stages = stage_ms(job)
        rows.append(
            {
                "wall_ms": finished - sent,
                "stages_ms": stages,
                "overhead_ms": finished - sent - stages,
                "upload_ms": created - sent,
                "queue_ms": started - created,
                "worker_ms": finished - started - stages,
            }
        )
    rows = rows[1:]  # the first job warms up the worker's process
    summary = {
        f"{key.removesuffix('_ms')}_median_ms": round(statistics.median(r[key] for r in rows), 1) for key in rows[0]
    }
    return {
        "jobs": jobs,
        **summary,
        "overhead_max_ms": round(max(r["overhead_ms"] for r in rows), 1),
        "target_overhead_median_ms": TARGETS["overhead_median_ms"],
    }


def bench_get_job(stack: Stack, job_id: str, connections: int, duration_s: float) -> dict:
    """Throughput, latency percentiles and CPU use of ``GET /v1/jobs/{job_id}`` under load."""
    processes = pids(stack)
    split = (os.cpu_count() or 1) >= 2
    if split:  # the gateway alone on core 0; this client and Valkey on core 1
        pin(processes["gateway"], {0})
        pin(os.getpid(), {1})
        if "valkey" in processes:
            pin(processes["valkey"], {1})
    try:
        result = run_load(
            "127.0.0.1",
            stack.options.port,
            f"/v1/jobs/{job_id}",
            {"Authorization": f"Bearer {stack.api_key}"},
            connections,
            1.0,
            duration_s,
            probe=lambda: cpu_seconds(processes["gateway"]),
        )
    finally:
        for pid in (processes["gateway"], os.getpid(), processes.get("valkey")):
            if pid is not None:
                pin(pid, all_cpus())
    return {
        "connections": connections,
        "seconds": duration_s,
        "requests": len(result.latencies),
        "requests_per_s": round(result.requests_per_s, 1),
        "p50_ms": round(result.percentile_ms(50), 2),
        "p90_ms": round(result.percentile_ms(90), 2),
        "p99_ms": round(result.percentile_ms(99), 2),
        "max_ms": round(max(result.latencies) * 1e3, 2),
        "non_200": sum(n for status, n in result.statuses.items() if status != 200),
        "gateway_cpu": round(result.probed / duration_s, 2),
        "client_cpu": round(result.client_cpu_s / duration_s, 2),
        "gateway_cpu_ms_per_request": round(result.probed / len(result.latencies) * 1e3, 3),
        "cores": "gateway on core 0, client and Valkey on core 1" if split else "one core for all",
        "target_requests_per_s": TARGETS["get_job_requests_per_s"],
        "target_p99_ms": TARGETS["get_job_p99_ms"],
    }


def warm_up(client: httpx.Client, stack: Stack, photo: bytes) -> None:
    """One job per pool process, so that every process has loaded its networks."""
    for job_id in [submit(client, photo) for _ in range(stack.options.concurrency)]:
        wait_succeeded(client, job_id)


def burst_s(client: httpx.Client, photo: bytes, jobs: int) -> float:
    """Seconds from submitting ``jobs`` uploads at once to the last one's success."""
    first = time.time() * 1e3
    ids = [submit(client, photo) for _ in range(jobs)]
    last = max(ms(wait_succeeded(client, job_id, poll_s=0.1)["finished_at"]) for job_id in ids)
    return (last - first) / 1e3


def throughput(stack: Stack, photo: bytes, jobs: int) -> dict:
    """Jobs per second for ``jobs`` submitted at once, after one warm-up job per pool process."""
    with api(stack) as client:
        warm_up(client, stack, photo)
        seconds = burst_s(client, photo, jobs)
    return {
        "processes": stack.options.concurrency,
        "jobs": jobs,
        "seconds": round(seconds, 2),
        "jobs_per_s": round(jobs / seconds, 3),
    }


@contextmanager
def file_server(photo: bytes) -> Iterator[str]:
    """A quiet HTTP server on 127.0.0.1 answering ``photo`` for any path; its base URL."""

    class Photo(BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802 (http.server's naming)
            self.send_response(200)
            self.send_header("content-type", "image/jpeg")
            self.send_header("content-length", str(len(photo)))
            self.end_headers()
            self.wfile.write(photo)

        def log_message(self, *args: object) -> None:
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Photo)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def batch_run(stack: Stack, photo: bytes, items: int) -> dict:
    """A batch of ``items`` photos by URL, then as many plain uploads, on one stack (after one
    warm-up job per pool process)."""
    with api(stack) as client, file_server(photo) as cdn:
        warm_up(client, stack, photo)
        manifest = {"items": [{"sku": f"SKU-{i:04d}", "image_url": f"{cdn}/{i}.jpg"} for i in range(items)]}
        sent = time.time() * 1e3
        response = client.post("/v1/batches", json=manifest)
        accepted = time.time() * 1e3
        response.raise_for_status()
        batch_id = response.json()["id"]
        while not (view := client.get(f"/v1/batches/{batch_id}", params={"limit": 0}).json())["done"]:
            time.sleep(0.5)
        rows = client.get(f"/v1/batches/{batch_id}/results").json()["items"]
        jobs = [client.get(f"/v1/jobs/{row['job_id']}").json() for row in rows if row["job_id"]]
        last = max(ms(job["finished_at"]) for job in jobs if job.get("finished_at"))
        batch_s = (last - sent) / 1e3
        plain_s = burst_s(client, photo, items)
    return {
        "processes": stack.options.concurrency,
        "items": items,
        "accept_s": round((accepted - sent) / 1e3, 3),
        "seconds": round(batch_s, 2),
        "items_per_s": round(items / batch_s, 3),
        "not_succeeded": sum(row["status"] != "succeeded" for row in rows),
        "counts": view["counts"],
        "plain_seconds": round(plain_s, 2),
        "plain_jobs_per_s": round(items / plain_s, 3),
        "overhead_per_item_ms": round((batch_s - plain_s) / items * 1e3, 1),
        "target_accept_s": TARGETS["batch_accept_s"],
    }


def machine() -> dict:
    """What else the machine was doing: its 1-minute load average as a benchmark starts."""
    return {"cpus": os.cpu_count(), "load_average_1m": round(os.getloadavg()[0], 2)}


def run(only: set[str], root: Path, photo: bytes, args: argparse.Namespace) -> dict:
    """The benchmarks named in ``only``, on stacks kept under ``root``; the report's sections."""
    report: dict = {}
    with service(root, 1) as stack, api(stack) as client:
        if "overhead" in only:
            report["overhead"] = machine() | bench_overhead(client, photo, args.jobs)
        if "get_job" in only:
            job_id = submit(client, photo)
            wait_succeeded(client, job_id)
            report["get_job"] = machine() | bench_get_job(stack, job_id, args.connections, args.duration)
        one = machine() | throughput(stack, photo, args.scaling_jobs) if "scaling" in only else None
    if one is not None:
        with service(root, 2) as stack:
            two = machine() | throughput(stack, photo, args.scaling_jobs)
        report["scaling"] = {
            "one": one,
            "two": two,
            "speedup": round(two["jobs_per_s"] / one["jobs_per_s"], 2),
            "target_speedup": TARGETS["scaling_speedup"],
        }
    if "batch" in only:
        runs = []
        for concurrency in (1, 2):
            with service(root / f"batch-{concurrency}", concurrency) as stack:
                runs.append(machine() | batch_run(stack, photo, args.batch_items))
        report["batch"] = {"one": runs[0], "two": runs[1]}
    return report


def print_table(report: dict) -> None:
    """The figures against their targets, with the machine's load average as each began."""
    print(f"{'service benchmarks on ' + str(os.cpu_count()) + ' cores':<44}{'value':>12}{'target':>10}")
    if "get_job" in report:
        r = report["get_job"]
        target = f">= {r['target_requests_per_s']}"
        print(f"{'GET /v1/jobs/{id} requests/s':<44}{r['requests_per_s']:>12}{target:>10}")
        print(f"{'  p50 / p90 ms':<44}{str(r['p50_ms']) + ' / ' + str(r['p90_ms']):>12}")
        print(f"{'  p99 ms':<44}{r['p99_ms']:>12}{'<= ' + str(r['target_p99_ms']):>10}")
        print(
            f"  {r['connections']} connections, {r['requests']} requests, {r['non_200']} not 200; CPU: gateway "
            f"{r['gateway_cpu']:.0%} ({r['gateway_cpu_ms_per_request']} ms a request), client "
            f"{r['client_cpu']:.0%} ({r['cores']}); load average {r['load_average_1m']}"
        )
    if "overhead" in report:
        r = report["overhead"]
        print(
            f"{'queue-and-store overhead per job, median ms':<44}{r['overhead_median_ms']:>12}"
            f"{'<= ' + str(r['target_overhead_median_ms']):>10}"
        )
        print(
            f"  max {r['overhead_max_ms']} ms over {r['jobs']} jobs: upload {r['upload_median_ms']}, queue "
            f"{r['queue_median_ms']}, worker {r['worker_median_ms']} ms (medians); "
            f"stages {r['stages_median_ms']} ms; "
            f"load average {r['load_average_1m']}"
        )
    if "scaling" in report:
        r = report["scaling"]
        print(f"{'2 worker processes vs 1, jobs/s ratio':<44}{r['speedup']:>12}{'>= ' + str(r['target_speedup']):>10}")
        for key in ("one", "two"):
            p = r[key]
            print(
                f"  {p['processes']} process(es): {p['jobs']} jobs in {p['seconds']} s, {p['jobs_per_s']} jobs/s; "
                f"load average {p['load_average_1m']}"
            )


def print_batch(report: dict) -> None:
    for key in ("one", "two"):
        r = report["batch"][key]
        print(
            f"{'batch of ' + str(r['items']) + ', ' + str(r['processes']) + ' process(es): accepted in s':<44}"
            f"{r['accept_s']:>12}{'<= ' + str(r['target_accept_s']):>10}"
        )
        print(
            f"  {r['items_per_s']} items/s ({r['seconds']} s), {r['not_succeeded']} not succeeded {r['counts']}; "
            f"plain uploads {r['plain_jobs_per_s']} jobs/s: {r['overhead_per_item_ms']} ms more an item; "
            f"load average {r['load_average_1m']}"
        )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default="get_job,overhead,scaling", help="comma-separated: " + ",".join(BENCHMARKS))
    parser.add_argument("--duration", type=float, default=10.0, help="seconds of load for get_job")
    parser.add_argument("--connections", type=int, default=8)
    parser.add_argument("--jobs", type=int, default=6, help="jobs measured for overhead (after a warm-up)")
    parser.add_argument("--scaling-jobs", type=int, default=8)
    parser.add_argument("--batch-items", type=int, default=200)
    parser.add_argument("--photo", type=Path, default=PHOTO)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    only = set(args.only.split(","))
    if only - set(BENCHMARKS):
        parser.error(f"unknown benchmarks: {', '.join(sorted(only - set(BENCHMARKS)))}")
    with tempfile.TemporaryDirectory(prefix="bench-service-") as tmp:
        report = run(only, Path(tmp), args.photo.read_bytes(), args)
    print_table(report)
    if "batch" in report:
        print_batch(report)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    previous = json.loads(args.out.read_text()) if args.out.exists() else {}
    args.out.write_text(json.dumps(previous | report, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
