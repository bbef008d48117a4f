"""``X-Request-Id`` on every answer of the real gateway, errors and refused bodies included,
and in its log records."""

import re
import socket

from tests.support.images import encode
from tests.support.processes import wait_until


def raw(gateway, request: bytes) -> bytes:
    """The head of the answer to ``request`` sent as is (a declared body that never comes)."""
    with socket.create_connection(("127.0.0.1", gateway.port), timeout=10) as sock:
        sock.sendall(request)
        answer = b""
        while b"\r\n\r\n" not in answer and (chunk := sock.recv(65536)):
            answer += chunk
        return answer.split(b"\r\n\r\n")[0]


def test_every_answer_carries_a_request_id_and_the_log_names_it(gateway):
    with gateway.client() as client:
        ids = {client.get("/healthz").headers["x-request-id"] for _ in range(3)}
        assert len(ids) == 3 and all(re.fullmatch(r"[0-9a-f]{32}", i) for i in ids)
        assert (
            client.get("/v1/jobs/nope", headers={"X-Request-Id": "shop-7:a.b"}).headers["x-request-id"] == "shop-7:a.b"
        )
        refused = client.get("/v1/jobs", headers={"X-Request-Id": "bad id\twith spaces"})
        assert re.fullmatch(r"[0-9a-f]{32}", refused.headers["x-request-id"])
        too_big = raw(gateway, b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 1000000000\r\n\r\n")
        assert too_big.startswith(b"HTTP/1.1 413") and b"\r\nx-request-id: " in too_big.lower()
        job = client.post("/v1/jobs", files={"image": ("a.jpg", encode("JPEG"))}, data={"garment": "top"}).json()
        deleted = client.delete(f"/v1/jobs/{job['id']}", headers={"X-Request-Id": "privacy-req-1"})
        assert deleted.status_code == 200 and deleted.headers["x-request-id"] == "privacy-req-1"
    line = wait_until(
        lambda: next((x for x in gateway.log.read_text().splitlines() if "privacy-req-1" in x), None),
        10,
        "the delete's log record",
    )
    assert job["id"] in line and "deleted" in line
    with gateway.client(None) as anonymous:
        assert anonymous.get("/v1/jobs").headers["x-request-id"]  # a 401 too


def test_a_request_the_server_cannot_parse_gets_a_problem_too(gateway):
    import json

    from services.gateway.protocol import PROTOCOL
    from services.run import GATEWAY_PROTOCOL

    assert PROTOCOL == GATEWAY_PROTOCOL
    with socket.create_connection(("127.0.0.1", gateway.port), timeout=10) as sock:
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nBad Header Without Colon\r\n\r\n")
        answer = b""
        while chunk := sock.recv(65536):
            answer += chunk
    head, _, body = answer.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 400") and b"content-type: application/problem+json" in head.lower()
    problem = json.loads(body)
    assert problem["status"] == 400 and problem["type"] == "urn:garment-digitizer:problem:bad-request"
