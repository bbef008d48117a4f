"""Photos by URL: a GET through the same guard as webhooks (``addresses.check_target``, the
checked addresses pinned, no redirects, no proxies), under a wall-clock deadline and a size cap,
the body streamed and counted so that a large or endless answer is cut off, not held.

Errors are ``FetchError`` with the job error code a client sees: ``image-unreachable``
(refused address, DNS, connection, timeout, a status other than 200, a redirect) or
``image-too-large``.
"""

import threading

import httpx

from services.webhooks.addresses import (
    BlockedTarget,
    Network,
    Resolver,
    UnresolvedTarget,
    check_target,
    system_resolver,
)
from services.webhooks.pinning import pinned_client


class FetchError(Exception):
    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


def fetch_image(
    url: str,
    allowed: list[Network],
    max_bytes: int,
    deadline_s: float,
    timeout_s: float,
    resolve: Resolver = system_resolver,
) -> bytes:
    """The body of ``url`` (at most ``max_bytes``), fetched within ``deadline_s``."""
    try:
        addresses = check_target(url, allowed, resolve)
    except (BlockedTarget, UnresolvedTarget) as exc:
        raise FetchError("image-unreachable", f"image_url: {exc}") from None
    outcome: dict[str, bytes | BaseException] = {}
    client = pinned_client(min(timeout_s, deadline_s))

    def get() -> None:
        try:
            outcome["body"] = _get(client, url, addresses, max_bytes)
        except BaseException as exc:  # handed to the caller's thread
            outcome["error"] = exc

    thread = threading.Thread(target=get, name="image-fetch", daemon=True)
    thread.start()
    thread.join(deadline_s)
    if thread.is_alive():
        client.close()  # closes the connection under the blocked read
        raise FetchError("image-unreachable", f"image_url: no complete answer within {deadline_s:g} s")
    client.close()
    error = outcome.get("error")
    if isinstance(error, FetchError):
        raise error
    if isinstance(error, httpx.HTTPError):
        raise FetchError("image-unreachable", f"image_url: {type(error).__name__}: {error}") from None
    if isinstance(error, BaseException):
        raise error
    body = outcome["body"]
    assert isinstance(body, bytes)
    return body


def _get(client: httpx.Client, url: str, addresses: list, max_bytes: int) -> bytes:
    target = httpx.URL(url)
    host = target.netloc.decode("ascii")
    extensions = {"sni_hostname": target.raw_host.decode("ascii")} if target.scheme == "https" else {}
    last: Exception | None = None
    for address in addresses:
        request = client.build_request(
            "GET", target.copy_with(host=str(address)), headers={"Host": host}, extensions=extensions
        )
        try:
            response = client.send(request, stream=True)
        except httpx.ConnectError as exc:  # nothing was sent: the next address may answer
            last = exc
            continue
        try:
            if response.status_code != 200:
                moved = " (redirects are not followed)" if 300 <= response.status_code < 400 else ""
                raise FetchError("image-unreachable", f"image_url answered {response.status_code}{moved}")
            declared = response.headers.get("content-length")
            if declared is not None and declared.isdigit() and int(declared) > max_bytes:
                raise FetchError("image-too-large", f"image_url is {declared} bytes; the limit is {max_bytes}")
            chunks, size = [], 0
            for chunk in response.iter_bytes():
                size += len(chunk)
                if size > max_bytes:
                    raise FetchError("image-too-large", f"image_url is more than {max_bytes} bytes")
                chunks.append(chunk)
            return b"".join(chunks)
        finally:
            response.close()
    raise last or FetchError("image-unreachable", f"image_url: no address of {url!r} to call")
