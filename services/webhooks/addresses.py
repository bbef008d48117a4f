"""The SSRF guard: a webhook goes only to public addresses over https, checked on the
addresses its host resolves to, unless an address is in an explicitly allowed network.

``check_target`` answers the addresses it checked, and the delivery connects to those and no
others (``services.webhooks.pinning``): a DNS answer that changes between the check and the
connection (rebinding) never reaches the connection. The resolver is a parameter, so that a
deployment (or a test) can put its own in front of the system's.
"""

import ipaddress
import socket
from collections.abc import Callable
from urllib.parse import urlsplit

Network = ipaddress.IPv4Network | ipaddress.IPv6Network
Address = ipaddress.IPv4Address | ipaddress.IPv6Address
# (host, port) -> the host's addresses as text; raises UnresolvedTarget when there are none.
Resolver = Callable[[str, int], list[str]]


class BlockedTarget(ValueError):
    """The URL must never be called (permanent)."""


class UnresolvedTarget(OSError):
    """The host does not resolve now (worth retrying)."""


def parse_networks(text: str) -> list[Network]:
    return [ipaddress.ip_network(part.strip()) for part in text.split(",") if part.strip()]


def system_resolver(host: str, port: int) -> list[str]:
    """The addresses of ``host`` from the system's resolver (``getaddrinfo``), in its order."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise UnresolvedTarget(f"{host} does not resolve ({exc.strerror})") from None
    # the host of an AF_INET or AF_INET6 sockaddr, the families a host name resolves to, is a str
    return [str(info[4][0]) for info in infos]


def check_target(url: str, allowed: list[Network], resolve: Resolver = system_resolver) -> list[Address]:
    """The addresses that ``url`` may be called at, in the resolver's order; raises
    ``BlockedTarget`` unless every address of the URL's host may be called."""
    parts = urlsplit(url)
    if parts.scheme not in ("https", "http") or not parts.hostname:
        raise BlockedTarget(f"{url!r} is not an http(s) URL")
    try:
        literal = [ipaddress.ip_address(parts.hostname)]  # an address in the URL: nothing to resolve
    except ValueError:
        literal = None
    port = parts.port or (443 if parts.scheme == "https" else 80)
    answers = literal or [ipaddress.ip_address(text.split("%")[0]) for text in resolve(parts.hostname, port)]
    addresses = list(dict.fromkeys(answers))
    if not addresses:
        raise UnresolvedTarget(f"{parts.hostname} resolves to no address")
    listed = {a for a in addresses if any(a in net for net in allowed)}
    for address in addresses:
        if address not in listed and not address.is_global:
            raise BlockedTarget(f"{parts.hostname} resolves to {address}, which is not a public address")
    if parts.scheme != "https" and len(listed) != len(addresses):
        raise BlockedTarget("webhooks to public addresses must use https")
    return addresses
