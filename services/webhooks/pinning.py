"""Requests to the very addresses that the SSRF guard checked (no DNS lookup after the check).

The request goes to ``scheme://<checked address>:port/path`` and keeps the URL's host where
the receiver sees it: the ``Host`` header and, over https, the TLS server name (SNI), against
which the certificate is verified as usual (httpcore's ``sni_hostname`` request extension).
Connections are not kept alive: a pooled connection is keyed by address, so a later webhook of
another host at the same address could otherwise reuse a TLS session verified for the first.
"""

import ssl
from collections.abc import Mapping, Sequence

import httpx

from services.webhooks.addresses import Address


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


def post_pinned(
    client: httpx.Client, url: str, addresses: Sequence[Address], content: bytes, headers: Mapping[str, str]
) -> httpx.Response:
    """POST ``content`` to ``url`` through a connection to one of ``addresses``, tried in order
    until one connects; raises the last ``httpx.ConnectError`` when none does."""
    if not addresses:
        raise ValueError(f"no checked address to call {url!r} at")
    target = httpx.URL(url)
    host = target.netloc.decode("ascii")  # host[:port] as the URL has it (IDNA-encoded)
    extensions = {"sni_hostname": target.raw_host.decode("ascii")} if target.scheme == "https" else {}

    def post(address: Address) -> httpx.Response:
        return client.post(
            target.copy_with(host=str(address)),
            content=content,
            headers={**headers, "Host": host},
            extensions=extensions,
        )

    for address in addresses[:-1]:
        try:
            return post(address)
        except httpx.ConnectError:  # nothing was sent: the next address may answer
            continue
    return post(addresses[-1])  # the last one: its ConnectError is the caller's
