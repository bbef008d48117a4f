"""Standard Webhooks signatures and the SSRF guard (address literals, or a resolver of the
test's own: no DNS)."""

import ipaddress

import pytest

from services.webhooks.addresses import BlockedTarget, UnresolvedTarget, check_target, parse_networks
from services.webhooks.signing import new_secret, sign


def test_signature_matches_the_specs_example():
    # The example of the Standard Webhooks specification's reference libraries.
    secret = "whsec_MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw"
    body = b'{"test": 2432232314}'
    assert (
        sign(secret, "msg_p5jXN8AQM9LWM0D4loKWxJek", 1614265330, body)
        == "v1,g0hM9SsE+OTPJTGt/tmIKtSyZlE3uFJELVlNIOLJ1OE="
    )


def test_new_secrets():
    a, b = new_secret(), new_secret()
    assert a.startswith("whsec_") and a != b
    with pytest.raises(ValueError, match="whsec_"):
        sign("plain", "id", 1, b"")


LOOPBACK = parse_networks("127.0.0.0/8")


@pytest.mark.parametrize(
    "url,allowed,message",
    [
        ("http://127.0.0.1:9/hook", [], "127.0.0.1, which is not a public address"),
        ("https://10.1.2.3/hook", LOOPBACK, "not a public address"),
        ("https://169.254.169.254/latest/meta-data", LOOPBACK, "not a public address"),
        ("https://[::1]/hook", LOOPBACK, "::1, which is not a public address"),
        ("https://[fd00::1]/hook", [], "not a public address"),
        ("http://8.8.8.8/hook", [], "must use https"),
        ("ftp://8.8.8.8/x", [], "not an http(s) URL"),
        ("https://[64:ff9b::a00:1]/hook", [], "not a public address"),  # NAT64 of 10.0.0.1
        ("https://[2002:a9fe:a9fe::1]/hook", [], "not a public address"),  # 6to4 of 169.254.169.254
        ("https://[64:ff9b:1::808:808]/hook", [], "not a public address"),  # a local NAT64
        ("https://[ff0e::1]/hook", [], "not a public address"),  # multicast
        ("https://224.0.0.251/hook", [], "not a public address"),
    ],
)
def test_blocked_targets(url, allowed, message):
    with pytest.raises(BlockedTarget, match=message.replace("(", r"\(").replace(")", r"\)")):
        check_target(url, allowed)


def test_allowed_targets():
    check_target("https://8.8.8.8/hook", [])  # public, https: checked, never called here
    check_target("https://[64:ff9b::808:808]/hook", [])  # NAT64 and 6to4 of a public address
    check_target("https://[2002:808:808::1]/hook", [])
    check_target("http://127.0.0.1:8080/hook", LOOPBACK)  # allowlisted: plain http too
    assert parse_networks(" 127.0.0.0/8, ::1/128 ") == [
        ipaddress.ip_network("127.0.0.0/8"),
        ipaddress.ip_network("::1/128"),
    ]


def test_the_checked_addresses_are_answered():
    assert check_target("https://8.8.8.8/hook", []) == [ipaddress.ip_address("8.8.8.8")]
    asked = []

    def resolve(host: str, port: int) -> list[str]:
        asked.append((host, port))
        return ["8.8.4.4", "2001:4860:4860::8888", "8.8.4.4"]

    assert check_target("https://hooks.example.test/hook", [], resolve) == [
        ipaddress.ip_address("8.8.4.4"),
        ipaddress.ip_address("2001:4860:4860::8888"),
    ]  # in order, once each
    assert asked == [("hooks.example.test", 443)]
    check_target("https://[::1]:8443/hook", parse_networks("::1/128"), resolve)  # a literal: no lookup
    assert len(asked) == 1
    with pytest.raises(UnresolvedTarget, match="hooks.example.test resolves to no address"):
        check_target("https://hooks.example.test/hook", [], lambda host, port: [])
