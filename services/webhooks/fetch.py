"""Photos by URL: a GET through the same guard as webhooks (``addresses.check_target``, the
checked addresses pinned, no redirects, no proxies), under a wall-clock deadline and a size cap,
the body streamed and counted so that a large or endless answer is cut off, not held.

Errors are ``FetchError`` with the job error code a client sees: ``image-unreachable``
(refused address, DNS, connection, timeout, a status other than 200, a redirect) or
``image-too-large``.
"""

from functools import partial

import httpx

from services.webhooks.addresses import (
    BlockedTarget,
    Network,
    Resolver,
    UnresolvedTarget,
    check_target,
    system_resolver,
)
from services.webhooks.pinning import DeadlineExceeded, pinned_client, send_pinned, within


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
    client = pinned_client(min(timeout_s, deadline_s))
    try:
        return within(deadline_s, client, lambda: send_pinned(client, "GET", url, addresses, partial(_body, max_bytes)))
    except DeadlineExceeded:
        raise FetchError("image-unreachable", f"image_url: no complete answer within {deadline_s:g} s") from None
    except httpx.HTTPError as exc:
        raise FetchError("image-unreachable", f"image_url: {type(exc).__name__}: {exc}") from None
    finally:
        client.close()


def _body(max_bytes: int, response: httpx.Response) -> bytes:
    """The body of a 200 answer, at most ``max_bytes``, counted as it streams."""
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
