"""A Python client of the API v1, for a shop's backend: submit photos (files or URLs) and
catalog batches, wait for them as ``Retry-After`` asks, download the outputs, and verify the
webhooks we send. It needs ``httpx`` and answers the API's own models (``api_schemas``:
``JobPublic``, ``BatchPublic``, ``BatchResult``).

    from services.client import Client

    with Client("https://api.example.com", key) as gd:
        job = gd.wait(gd.submit("tee.jpg", garment="top").id)
        gd.download(job, "out/")
        batch = gd.submit_batch([{"sku": "TS-1", "image_url": "https://cdn.example.com/ts-1.jpg"}])
        rows = gd.batch_results(gd.wait_batch(batch.id).id)

From a shell, against a running service (the key from ``--key`` or ``GD_API_KEY``):

    python -m services.client submit PHOTO [--garment top] [--wait] [--out DIR]
    python -m services.client batch MANIFEST.json [--wait] [--csv results.csv]
    python -m services.client receive --port 9000 --secret whsec_...   # an example webhook receiver

Requests that can be repeated safely are retried on ``429``, ``503`` and lost connections,
waiting as the answer's ``Retry-After`` says: reads, and creations, which always carry an
``Idempotency-Key`` (one is made when none is given), so a retry never makes a second job.
Other answers outside 2xx raise ``ApiError`` with the RFC 9457 problem document.
"""

import base64
import hashlib
import hmac
import json
import re
import time
import uuid
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import httpx
from pydantic import ValidationError

from api_schemas.batches import BatchPublic, BatchResult, BatchResults
from api_schemas.jobs import JobPublic

RETRY_STATUSES = {429, 503}
WEBHOOK_TOLERANCE_S = 300  # the Standard Webhooks default


class ApiError(RuntimeError):
    """An answer outside 2xx; ``problem`` is its RFC 9457 body (``type``, ``detail``, ...)."""

    def __init__(self, status: int, problem: dict[str, Any]) -> None:
        super().__init__(f"{status} {problem.get('title', '')}: {problem.get('detail', '')}".strip())
        self.status = status
        self.problem = problem
        # the last segment of the type: urn:garment-digitizer:problem:job-not-found -> job-not-found
        self.code = re.split(r"[/:]", str(problem.get("type", "")))[-1]


class InvalidWebhook(ValueError):
    pass


def _photo(image: str | Path | bytes, field: str) -> tuple[str, bytes]:
    if isinstance(image, bytes):
        return field, image
    path = Path(image)
    return path.name, path.read_bytes()


class Client:
    """The API at ``url`` (``https://api.example.com``) with the API key ``key``."""

    def __init__(
        self,
        url: str,
        key: str,
        timeout: float = 60.0,
        retries: int = 4,
        transport: httpx.BaseTransport | None = None,
    ) -> None:
        self.http = httpx.Client(
            base_url=url.rstrip("/"),
            headers={"Authorization": f"Bearer {key}"},
            timeout=timeout,
            transport=transport,
        )
        self.retries = retries

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def close(self) -> None:
        self.http.close()

    def _request(self, method: str, path: str, retry: bool = True, **kwargs: Any) -> httpx.Response:
        """One request, retried on 429/503 and lost connections when ``retry``."""
        for attempt in range(self.retries + 1):
            last = attempt == self.retries or not retry
            try:
                response = self.http.request(method, path, **kwargs)
            except httpx.TransportError:
                if last:
                    raise
                time.sleep(min(2.0**attempt, 30.0))
                continue
            if response.status_code in RETRY_STATUSES and not last:
                time.sleep(_retry_after(response, 2.0**attempt))
                continue
            if response.is_error:
                try:
                    problem = response.json()
                except ValueError:
                    problem = {"detail": response.text[:500]}
                raise ApiError(response.status_code, problem if isinstance(problem, dict) else {})
            return response
        raise AssertionError("unreachable")

    # --- jobs -----------------------------------------------------------------------------

    def submit(
        self,
        image: str | Path | bytes | None = None,
        *,
        image_url: str | None = None,
        back_image: str | Path | bytes | None = None,
        back_image_url: str | None = None,
        garment: str = "auto",
        webhook_url: str | None = None,
        metadata: Mapping[str, Any] | None = None,
        options: Mapping[str, Any] | None = None,
        idempotency_key: str | None = None,
    ) -> JobPublic:
        """Queue a job for a photo (a file, its bytes, or ``image_url``); the job as accepted.
        ``options``: ``body``, ``atlas_size``, ``inpaint``, ``back`` (see the API reference)."""
        if (image is None) == (image_url is None):
            raise ValueError("give exactly one of image and image_url")
        data: dict[str, Any] = {"garment": garment, **{k: str(v) for k, v in (options or {}).items()}}
        if back_image is not None and back_image_url is not None:
            raise ValueError("give at most one of back_image and back_image_url")
        if image_url:
            data["image_url"] = image_url
        if back_image_url:
            data["back_image_url"] = back_image_url
        if webhook_url:
            data["webhook_url"] = webhook_url
        if metadata:
            data["metadata"] = json.dumps(dict(metadata))
        files = {}
        if image is not None:
            files["image"] = _photo(image, "image")
        if back_image is not None:
            files["back_image"] = _photo(back_image, "back_image")
        headers = {"Idempotency-Key": idempotency_key or str(uuid.uuid4())}
        response = self._request("POST", "/v1/jobs", data=data, files=files or None, headers=headers)
        return JobPublic.model_validate_json(response.content)

    def job(self, job_id: str) -> JobPublic:
        return JobPublic.model_validate_json(self._request("GET", f"/v1/jobs/{job_id}").content)

    def wait(
        self, job_id: str, timeout: float = 600.0, on_update: Callable[[JobPublic], None] | None = None
    ) -> JobPublic:
        """Poll until the job ends (as each answer's ``Retry-After`` asks); the ended job.
        ``on_update`` sees every answer; raises ``TimeoutError`` past ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while True:
            response = self._request("GET", f"/v1/jobs/{job_id}")
            job = JobPublic.model_validate_json(response.content)
            if on_update:
                on_update(job)
            if job.status.terminal:
                return job
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} is still {job.status.value} after {timeout:g} s")
            time.sleep(_retry_after(response, 1.0))

    def download(self, job: JobPublic, out: str | Path, inputs: bool = False) -> list[Path]:
        """Write the job's output artifacts (and its inputs with ``inputs``) into ``out``."""
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        written = []
        for artifact in job.artifacts:
            if artifact.name.startswith("input_") and not inputs:
                continue
            path = folder / Path(artifact.name).name
            path.write_bytes(self._request("GET", artifact.href).content)
            written.append(path)
        return written

    def cancel(self, job_id: str) -> JobPublic:
        return JobPublic.model_validate_json(self._request("POST", f"/v1/jobs/{job_id}/cancel").content)

    def delete(self, job_id: str) -> JobPublic:
        """Delete the job's photos and outputs; the tombstone."""
        return JobPublic.model_validate_json(self._request("DELETE", f"/v1/jobs/{job_id}").content)

    # --- batches --------------------------------------------------------------------------

    def submit_batch(
        self,
        items: list[Mapping[str, Any]],
        webhook_url: str | None = None,
        idempotency_key: str | None = None,
    ) -> BatchPublic:
        """Queue a manifest of ``{sku, image_url, garment?, metadata?}`` items; the batch."""
        body: dict[str, Any] = {"items": [dict(item) for item in items]}
        if webhook_url:
            body["webhook_url"] = webhook_url
        headers = {"Idempotency-Key": idempotency_key or str(uuid.uuid4())}
        response = self._request("POST", "/v1/batches", json=body, headers=headers)
        return BatchPublic.model_validate_json(response.content)

    def batch(self, batch_id: str, cursor: str | None = None, limit: int = 100) -> BatchPublic:
        params: dict[str, Any] = {"limit": limit} | ({"cursor": cursor} if cursor else {})
        return BatchPublic.model_validate_json(self._request("GET", f"/v1/batches/{batch_id}", params=params).content)

    def wait_batch(
        self, batch_id: str, timeout: float = 3600.0, on_update: Callable[[BatchPublic], None] | None = None
    ) -> BatchPublic:
        """Poll the batch's counts until every item has ended; the batch (without items)."""
        deadline = time.monotonic() + timeout
        while True:
            response = self._request("GET", f"/v1/batches/{batch_id}", params={"limit": 0})
            batch = BatchPublic.model_validate_json(response.content)
            if on_update:
                on_update(batch)
            if batch.done:
                return batch
            if time.monotonic() > deadline:
                raise TimeoutError(f"batch {batch_id} is {batch.progress:.0%} done after {timeout:g} s")
            time.sleep(_retry_after(response, 5.0))

    def batch_results(self, batch_id: str) -> list[BatchResult]:
        """Each item's outcome: sku, job_id, status, error, artifact hrefs, quality figures."""
        return BatchResults.model_validate_json(self._request("GET", f"/v1/batches/{batch_id}/results").content).items

    def batch_csv(self, batch_id: str) -> str:
        return self._request("GET", f"/v1/batches/{batch_id}/results", params={"format": "csv"}).text

    def cancel_batch(self, batch_id: str) -> BatchPublic:
        return BatchPublic.model_validate_json(self._request("POST", f"/v1/batches/{batch_id}/cancel").content)


def _retry_after(response: httpx.Response, default: float) -> float:
    try:
        return min(max(float(response.headers.get("Retry-After", default)), 0.0), 60.0)
    except ValueError:
        return default


def verify_webhook(
    secrets: str | list[str], headers: Mapping[str, str], body: bytes, now: float | None = None
) -> dict[str, Any]:
    """The event of a webhook request whose Standard Webhooks signature one of ``secrets``
    (``whsec_...``; both during a rotation) made, sent within 5 minutes; raises
    ``InvalidWebhook`` otherwise. ``headers`` as received (names in any case)."""
    lower = {k.lower(): v for k, v in headers.items()}
    try:
        msg_id, stamp, signatures = lower["webhook-id"], lower["webhook-timestamp"], lower["webhook-signature"]
        timestamp = int(stamp)
    except (KeyError, ValueError):
        raise InvalidWebhook("missing or malformed webhook-id, webhook-timestamp or webhook-signature") from None
    if abs((time.time() if now is None else now) - timestamp) > WEBHOOK_TOLERANCE_S:
        raise InvalidWebhook(f"the timestamp {timestamp} is more than {WEBHOOK_TOLERANCE_S} s away")
    sent = {s.split(",", 1)[1] for s in signatures.split() if s.startswith("v1,")}
    for secret in [secrets] if isinstance(secrets, str) else secrets:
        key = base64.b64decode(secret.removeprefix("whsec_"))
        digest = hmac.new(key, f"{msg_id}.{timestamp}.".encode() + body, hashlib.sha256).digest()
        expected = base64.b64encode(digest).decode()
        if any(hmac.compare_digest(expected, s) for s in sent):
            return json.loads(body)
    raise InvalidWebhook("no signature matches the secret")


def receive(port: int, secrets: list[str], host: str = "127.0.0.1") -> None:
    """An example webhook receiver: verifies each POST's signature and prints its event; answers
    204, or 400 to a request that does not verify (we retry it, as for any non-2xx)."""
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

    class Hook(BaseHTTPRequestHandler):
        def do_POST(self) -> None:  # noqa: N802 (http.server's naming)
            body = self.rfile.read(int(self.headers.get("content-length", 0)))
            try:
                event = verify_webhook(secrets, dict(self.headers.items()), body)
            except InvalidWebhook as exc:
                print(f"refused: {exc}", flush=True)
                self.send_response(400)
            else:
                data = event.get("data", {})
                print(f"{event['type']} {data.get('id')} {data.get('status', '')}".rstrip(), flush=True)
                self.send_response(204)
            self.end_headers()

        def log_message(self, *args: object) -> None:
            pass

    server = ThreadingHTTPServer((host, port), Hook)
    print(f"receiving webhooks on http://{host}:{server.server_address[1]}/", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()


def main(argv: list[str] | None = None) -> int:
    import argparse
    import os
    import sys

    parser = argparse.ArgumentParser(prog="python -m services.client", description=__doc__.split("\n\n")[0])
    parser.add_argument("--url", default=os.environ.get("GD_API_URL", "http://127.0.0.1:8000"))
    parser.add_argument("--key", default=os.environ.get("GD_API_KEY"), help="an API key (default: $GD_API_KEY)")
    commands = parser.add_subparsers(dest="command", required=True)
    one = commands.add_parser("submit", help="digitize a photo (a file, or an https URL)")
    one.add_argument("photo")
    one.add_argument("--garment", default="auto")
    one.add_argument("--back", help="a back photo (a file, or an https URL)")
    one.add_argument("--webhook-url")
    one.add_argument("--wait", action="store_true", help="wait for the job to end")
    one.add_argument("--out", type=Path, help="write the outputs here (implies --wait)")
    many = commands.add_parser("batch", help="submit a manifest: a JSON list of {sku, image_url, ...}")
    many.add_argument("manifest", type=Path)
    many.add_argument("--webhook-url")
    many.add_argument("--wait", action="store_true")
    many.add_argument("--csv", type=Path, help="write the results as CSV here (implies --wait)")
    hook = commands.add_parser("receive", help="an example webhook receiver that verifies signatures")
    hook.add_argument("--port", type=int, default=9000)
    hook.add_argument("--host", default="127.0.0.1")
    hook.add_argument("--secret", action="append", required=True, help="whsec_...; twice during a rotation")
    args = parser.parse_args(argv)
    if args.command == "receive":
        receive(args.port, args.secret, args.host)
        return 0
    if not args.key:
        parser.error("no API key: pass --key or set GD_API_KEY")
    try:
        with Client(args.url, args.key) as gd:
            if args.command == "submit":
                url = args.photo if args.photo.startswith(("http://", "https://")) else None
                back_url = args.back if args.back and args.back.startswith(("http://", "https://")) else None
                job = gd.submit(
                    None if url else args.photo,
                    image_url=url,
                    back_image=None if back_url else args.back,
                    back_image_url=back_url,
                    garment=args.garment,
                    webhook_url=args.webhook_url,
                )
                print(f"job {job.id} {job.status.value}", flush=True)
                if args.wait or args.out:
                    job = gd.wait(job.id, on_update=lambda j: print(f"  {j.status.value} {j.stage or ''}"))
                    if job.status.value != "succeeded":
                        print(f"job {job.id} {job.status.value}: {job.error}", file=sys.stderr)
                        return 1
                    for path in gd.download(job, args.out) if args.out else []:
                        print(f"  wrote {path}")
                return 0
            items = json.loads(args.manifest.read_text())
            batch = gd.submit_batch(items["items"] if isinstance(items, dict) else items, args.webhook_url)
            print(f"batch {batch.id}: {batch.count} items {batch.counts}", flush=True)
            if args.wait or args.csv:
                batch = gd.wait_batch(batch.id, on_update=lambda b: print(f"  {b.progress:.0%} {b.counts}"))
                if args.csv:
                    args.csv.write_text(gd.batch_csv(batch.id))
                    print(f"  wrote {args.csv}")
            return 0
    except (ApiError, TimeoutError, httpx.HTTPError, OSError, ValueError, ValidationError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
