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


NAT64 = ipaddress.ip_network("64:ff9b::/96")  # the well-known prefix: the IPv4 address in the last 32 bits
NAT64_LOCAL = ipaddress.ip_network("64:ff9b:1::/48")  # a network's own translators
SIX_TO_FOUR = ipaddress.ip_network("2002::/16")  # the IPv4 address in bits 16-48


def is_public(address: Address) -> bool:
    """Whether ``address`` is a public unicast address. Python's ``is_global`` also passes
    multicast, and IPv6 addresses that carry an IPv4 one (NAT64, 6to4) whatever that is: those
    are public only when the IPv4 address inside is."""
    if not address.is_global or address.is_multicast:
        return False
    if isinstance(address, ipaddress.IPv6Address):
        if address in NAT64_LOCAL:
            return False
        if address in NAT64:
            return is_public(ipaddress.IPv4Address(int(address) & 0xFFFFFFFF))
        if address in SIX_TO_FOUR:
            return is_public(ipaddress.IPv4Address((int(address) >> 80) & 0xFFFFFFFF))
    return True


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
        if address not in listed and not is_public(address):
            raise BlockedTarget(f"{parts.hostname} resolves to {address}, which is not a public address")
    if parts.scheme != "https" and len(listed) != len(addresses):
        raise BlockedTarget("webhooks to public addresses must use https")
    return addresses
