"""``make demo``: digitize the bundled sample photo through the HTTP API, as a client would.

Submits ``services/demo/photo.jpg`` (a synthetic on-model photo with a T-shirt and trousers,
made by ``services.factory.synth.dataset``) to the service at ``--url``, polls the job (waiting as
its ``Retry-After`` says) with ``services.client``, then writes every output artifact and ``job.json`` into ``--out``.
When nothing answers at the default URL, the embedded stack of ``make run`` is started for
the demo and stopped afterwards (its output goes to ``var/demo-logs/``).

The API key is ``--key``, else ``GD_DEV_API_KEY``, else the development key that ``make run``
keeps in ``var/dev-api-key``.

    python -m services.demo.submit [--url http://127.0.0.1:8000] [--out out] [--photo P] [--garment auto]
"""

import argparse
import contextlib
import os
import sys
from collections.abc import Callable
from pathlib import Path

import httpx

from api_schemas.jobs import JobGarment, JobPublic
from services.client import ApiError, Client
from services.run import Options, Stack, StartupError
from services.settings import ROOT

PHOTO = Path(__file__).with_name("photo.jpg")
DEFAULT_URL = "http://127.0.0.1:8000"


class DemoError(RuntimeError):
    pass


def api_key(explicit: str | None, var: Path) -> str:
    key = explicit or os.environ.get("GD_DEV_API_KEY")
    path = var / "dev-api-key"
    if not key and path.exists():
        key = path.read_text().strip()
    if not key:
        raise DemoError(f"no API key: pass --key, set GD_DEV_API_KEY, or start `make run` once (it writes {path})")
    return key


def answers(url: str) -> bool:
    try:
        return httpx.get(url + "/healthz", timeout=2).status_code == 200
    except httpx.TransportError:
        return False


def progress_printer() -> Callable[[JobPublic], None]:
    """A callback printing the job's status and stage each time they change."""
    shown = None

    def show(job: JobPublic) -> None:
        nonlocal shown
        where = (job.status, job.stage)
        if where != shown:
            stage = f" ({job.stage}, {job.progress:.0%})" if job.stage else ""
            print(f"  {job.status.value}{stage}", flush=True)
            shown = where

    return show


def run_demo(url: str, key: str, photo: Path, garment: str, out: Path, timeout: float) -> int:
    with Client(url, key) as client:
        job = client.submit(photo, garment=garment, metadata={"source": "make demo"})
        print(f"submitted {photo.name} to {url}: job {job.id}", flush=True)
        try:
            job = client.wait(job.id, timeout, on_update=progress_printer())
        except TimeoutError as exc:
            raise DemoError(str(exc)) from None
        if job.status.value != "succeeded":
            code, detail = (job.error.code, job.error.detail) if job.error else (None, None)
            print(f"job {job.id} {job.status.value}: {code}: {detail}", file=sys.stderr)
            if code == "model-missing":
                print(
                    "the worker has no landmark model: run `make train-landmarks`, or start the service "
                    "with GD_LANDMARK_MODEL=path/to/landmarks.onnx",
                    file=sys.stderr,
                )
            return 1
        paths = client.download(job, out)
    (out / "job.json").write_text(job.model_dump_json(indent=2) + "\n")
    written = [(p.name, p.stat().st_size) for p in paths]
    timings = job.result.timings_ms if job.result else {}
    print(
        f"job {job.id} succeeded"
        + (f" ({timings['total']:.0f} ms in the pipeline)" if "total" in timings else "")
        + f"; wrote to {out}/:"
    )
    for name, size in written + [("job.json", (out / "job.json").stat().st_size)]:
        print(f"  {name:<22} {size:>10,} bytes")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--url", default=DEFAULT_URL, help="the service (default: the one of make run)")
    parser.add_argument("--out", type=Path, default=ROOT / "out")
    parser.add_argument("--photo", type=Path, default=PHOTO)
    parser.add_argument("--garment", default="auto", choices=list(JobGarment))
    parser.add_argument("--key", help="an API key (default: the development key)")
    parser.add_argument("--var", type=Path, default=ROOT / "var", help="the state folder of make run")
    parser.add_argument("--timeout", type=float, default=600, help="seconds to wait for the job")
    args = parser.parse_args(argv)
    url = args.url.rstrip("/")
    with contextlib.ExitStack() as stack:
        try:
            if not answers(url):
                if url != DEFAULT_URL:
                    raise DemoError(f"nothing answers at {url}/healthz")
                print(
                    f"nothing answers at {url}; starting the embedded service for the demo "
                    f"(output in {args.var / 'demo-logs'})",
                    flush=True,
                )
                stack.enter_context(Stack(Options(var=args.var, log_dir=args.var / "demo-logs")))
            return run_demo(url, api_key(args.key, args.var), args.photo, args.garment, args.out, args.timeout)
        except (DemoError, StartupError, ApiError, httpx.HTTPError) as exc:
            print(f"make demo: {exc}", file=sys.stderr)
            return 1


if __name__ == "__main__":
    sys.exit(main())
