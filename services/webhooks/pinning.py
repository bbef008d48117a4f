"""Requests to the very addresses that the SSRF guard checked (no DNS lookup after the check).

The request goes to ``scheme://<checked address>:port/path`` and keeps the URL's host where
the receiver sees it: the ``Host`` header and, over https, the TLS server name (SNI), against
which the certificate is verified as usual (httpcore's ``sni_hostname`` request extension).
Connections are not kept alive: a pooled connection is keyed by address, so a later webhook of
another host at the same address could otherwise reuse a TLS session verified for the first.

Only the status line and headers are read: the body is discarded unread when the connection
closes, and the whole exchange runs under a wall-clock deadline (``status_within``), since
httpx's timeouts bound each read, not a receiver that trickles a byte at a time.
"""

import ssl
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

import httpx

from services.webhooks.addresses import Address

T = TypeVar("T")


def pinned_client(timeout_s: float, verify: ssl.SSLContext | bool = True) -> httpx.Client:
    """An HTTP client for ``post_pinned``: no redirects, no proxies from the environment (a
    proxy would resolve the host itself), no keep-alive; ``verify`` as httpx takes it (the
    default trusts certifi's roots)."""
    return httpx.Client(
        timeout=timeout_s,
        follow_redirects=False,
        trust_env=False,
        verify=verify,
        limits=httpx.Limits(max_keepalive_connections=0),
    )


class DeadlineExceeded(Exception):
    """The receiver did not answer within the attempt's wall-clock deadline."""


def within(deadline_s: float, client: httpx.Client, call: Callable[[], T]) -> T:
    """``call()``'s result, or ``DeadlineExceeded`` once ``deadline_s`` has passed.

    The call runs in a thread; at the deadline ``client`` is closed, which closes the connection
    under it (its thread ends at its next read, within the client's read timeout), so ``client``
    must serve this one call."""
    outcome: dict[str, Any] = {}

    def run() -> None:
        try:
            outcome["value"] = call()
        except BaseException as exc:  # handed to the caller's thread
            outcome["error"] = exc

    thread = threading.Thread(target=run, name="pinned-call", daemon=True)
    thread.start()
    thread.join(deadline_s)
    if thread.is_alive():
        client.close()
        raise DeadlineExceeded(f"no answer within the {deadline_s:g} s deadline")
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]


def status_within(
    deadline_s: float,
    client: httpx.Client,
    url: str,
    addresses: Sequence[Address],
    content: bytes,
    headers: Mapping[str, str],
) -> int:
    """``post_pinned``'s status code within ``deadline_s`` (``within``)."""
    return within(deadline_s, client, lambda: post_pinned(client, url, addresses, content, headers))


def send_pinned(
    client: httpx.Client,
    method: str,
    url: str,
    addresses: Sequence[Address],
    read: Callable[[httpx.Response], T],
    content: bytes | None = None,
    headers: Mapping[str, str] | None = None,
) -> T:
    """Send ``method`` to ``url`` through a connection to one of ``addresses``, tried in order
    until one connects, and return ``read(response)`` (the response is closed after it, its
    body unread unless ``read`` streams it); raises the last ``httpx.ConnectError`` when none
    connects."""
    if not addresses:
        raise ValueError(f"no checked address to call {url!r} at")
    target = httpx.URL(url)
    host = target.netloc.decode("ascii")  # host[:port] as the URL has it (IDNA-encoded)
    extensions = {"sni_hostname": target.raw_host.decode("ascii")} if target.scheme == "https" else {}

    def send(address: Address) -> T:
        request = client.build_request(
            method,
            target.copy_with(host=str(address)),
            content=content,
            headers={**(headers or {}), "Host": host},
            extensions=extensions,
        )
        response = client.send(request, stream=True)
        try:
            return read(response)
        finally:
            response.close()

    for address in addresses[:-1]:
        try:
            return send(address)
        except httpx.ConnectError:  # nothing was sent: the next address may answer
            continue
    return send(addresses[-1])  # the last one: its ConnectError is the caller's


def post_pinned(
    client: httpx.Client, url: str, addresses: Sequence[Address], content: bytes, headers: Mapping[str, str]
) -> int:
    """POST ``content`` to ``url`` (``send_pinned``) and return the status code; the body is
    never read: a 400 MB answer costs nothing."""
    return send_pinned(client, "POST", url, addresses, lambda r: r.status_code, content, headers)
