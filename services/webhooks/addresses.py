"""The SSRF guard: a webhook goes only to public addresses over https, checked on the
addresses its host resolves to, unless an address is in an explicitly allowed network.

The connection resolves the host again, so a DNS answer that changes between the check and
the connection (rebinding) is not caught; pinning the checked address is left to do.
"""

import ipaddress
import socket
from urllib.parse import urlsplit

Network = ipaddress.IPv4Network | ipaddress.IPv6Network


class BlockedTarget(ValueError):
    """The URL must never be called (permanent)."""


class UnresolvedTarget(OSError):
    """The host does not resolve now (worth retrying)."""


def parse_networks(text: str) -> list[Network]:
    return [ipaddress.ip_network(part.strip()) for part in text.split(",") if part.strip()]


def check_target(url: str, allowed: list[Network]) -> None:
    """Raise ``BlockedTarget`` unless every address of the URL's host may be called."""
    parts = urlsplit(url)
    if parts.scheme not in ("https", "http") or not parts.hostname:
        raise BlockedTarget(f"{url!r} is not an http(s) URL")
    try:
        infos = socket.getaddrinfo(parts.hostname, parts.port or (443 if parts.scheme == "https" else 80),
                                   type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise UnresolvedTarget(f"{parts.hostname} does not resolve ({exc.strerror})") from None
    addresses = {ipaddress.ip_address(info[4][0].split("%")[0]) for info in infos}
    listed = {a for a in addresses if any(a in net for net in allowed)}
    for address in addresses - listed:
        if not address.is_global:
            raise BlockedTarget(f"{parts.hostname} resolves to {address}, which is not a public address")
    if parts.scheme != "https" and listed != addresses:
        raise BlockedTarget("webhooks to public addresses must use https")
