"""Every bad upload gets its own status and problem, over real HTTP; good ones of each format
are accepted."""

import os

import pytest

from tests.support.images import encode, jpeg_claiming, jpeg_with_stray_bytes, png_header_only

PROBLEM = "application/problem+json"
URN = "urn:garment-digitizer:problem:"


def post(client, image: bytes | None, filename: str = "photo.jpg", **fields):
    files = {"image": (filename, image, "image/jpeg")} if image is not None else None
    return client.post("/v1/jobs", files=files, data=fields)


def assert_problem(response, status: int, kind: str, *fragments: str) -> dict:
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == PROBLEM
    body = response.json()
    assert body["type"] == URN + kind
    assert body["status"] == status
    assert body["instance"] == "/v1/jobs"
    for fragment in fragments:
        assert fragment in body["detail"]
    return body


BAD_IMAGES = {
    "empty file": (b"", 422, "empty-image", ["image is empty"]),
    "text named .jpg": (
        b"this is not a photo\n" * 10,
        415,
        "unsupported-image-format",
        ["not a JPEG, PNG or WebP image by its content", "74 68 69 73"],
    ),
    "truncated JPEG": (encode("JPEG", (640, 480))[:3000], 422, "truncated-image", ["640x480 JPEG", "truncated"]),
    "JPEG header claiming 6000x6000 over 640x480 data": (
        jpeg_claiming(6000, 6000),
        422,
        "truncated-image",
        ["6000x6000 JPEG", "truncated", "premature end"],
    ),
    "progressive JPEG claiming 4000x3000": (
        jpeg_claiming(4000, 3000, progressive=True),
        422,
        "truncated-image",
        ["4000x3000 JPEG"],
    ),
    "1x1 PNG": (encode("PNG", (1, 1)), 422, "image-too-small", ["1x1", "at least 64 pixels"]),
    "30000x30000 PNG header": (
        png_header_only(30000, 30000),
        413,
        "too-many-pixels",
        ["30000x30000 = 900000000 pixels", "limit is 40000000"],
    ),
    "JPEG magic, garbage after": (b"\xff\xd8\xff" + os.urandom(2000), 422, "unreadable-image", ["starts like a JPEG"]),
}


@pytest.mark.parametrize("name", BAD_IMAGES)
def test_bad_image(gateway, name):
    data, status, kind, fragments = BAD_IMAGES[name]
    with gateway.client() as client:
        assert_problem(post(client, data), status, kind, *fragments)


def test_bad_back_image_is_named(gateway):
    with gateway.client() as client:
        response = client.post("/v1/jobs", files={"image": ("a.jpg", encode("JPEG")), "back_image": ("b.jpg", b"")})
    assert_problem(response, 422, "empty-image", "back_image is empty")


def test_body_over_the_limit_streams_to_a_413(gateway):
    """21 MB with Content-Length, then the same chunked (no length): both refused while
    streaming, and the gateway keeps answering."""
    blob = b"\xff\xd8\xff" + os.urandom(21 * 1024 * 1024)
    with gateway.client() as client:
        assert_problem(post(client, blob), 413, "body-too-large", "is 220", "limit is 20971520 bytes")

        def chunked():
            yield b'--b0undary\r\nContent-Disposition: form-data; name="image"; filename="a.jpg"\r\n\r\n'
            for start in range(0, len(blob), 1 << 20):
                yield blob[start : start + (1 << 20)]
            yield b"\r\n--b0undary--\r\n"

        response = client.post(
            "/v1/jobs", content=chunked(), headers={"Content-Type": "multipart/form-data; boundary=b0undary"}
        )
        assert_problem(response, 413, "body-too-large", "more than 20971520 bytes")
        assert client.get("/healthz").status_code == 200


def test_a_declared_large_body_that_never_comes_is_not_waited_on(gateway):
    """Content-Length 40 MB (over the limit, under the drain bound) and not a byte sent: the 413
    comes within the drain deadline instead of the connection being held forever."""
    import socket
    import time

    from services.gateway.uploads import DRAIN_S

    with socket.create_connection(("127.0.0.1", gateway.port), timeout=DRAIN_S + 10) as conn:
        started = time.monotonic()
        conn.sendall(
            b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: multipart/form-data; boundary=b\r\n"
            b"Content-Length: 40000000\r\n\r\n"
        )
        answer = b""
        # The status line and the problem body may come in separate segments.
        while b"body-too-large" not in answer and (chunk := conn.recv(4096)):
            answer += chunk
    assert answer.startswith(b"HTTP/1.1 413") and b"body-too-large" in answer
    assert time.monotonic() - started < DRAIN_S + 3


def test_job_options(gateway):
    """The CLI's options as form fields: stored and shown with the job; a bad one is a 422 that
    names it; none given: the defaults."""
    jpeg = encode("JPEG")
    with gateway.client() as client:
        job = post(client, jpeg, body="male_heavy", atlas_size="512", inpaint="ring", back="copy").json()
        assert job["options"] == {"body": "male_heavy", "atlas_size": 512, "inpaint": "ring", "back": "copy"}
        assert client.get(f"/v1/jobs/{job['id']}").json()["options"] == job["options"]
        assert post(client, jpeg).json()["options"] == {
            "body": "default",
            "atlas_size": 1024,
            "inpaint": "auto",
            "back": "plain",
        }
        for field, value in (("body", "giant"), ("atlas_size", "300"), ("inpaint", "magic"), ("back", "none")):
            problem = assert_problem(post(client, jpeg, **{field: value}), 422, "validation-error", field)
            assert problem["errors"][0]["loc"] == [field]


def test_form_fields(gateway):
    jpeg = encode("JPEG")
    with gateway.client() as client:
        body = assert_problem(post(client, jpeg, garment="dress"), 422, "validation-error", "garment")
        choices = "'auto', 'top', 'bottom', 'tshirt', 'long_sleeve', 'tank_top', 'trousers' or 'shorts'"
        assert body["errors"] == [{"loc": ["garment"], "msg": f"Input should be {choices}"}]
        job = post(client, jpeg, garment="shorts").json()
        assert job["status"] == "queued" and job["garment"] == "shorts"
        body = assert_problem(
            post(client, jpeg, metadata="{sku: 1"), 422, "validation-error", "metadata: not valid JSON"
        )
        assert body["errors"][0]["loc"] == ["metadata"]
        body = assert_problem(
            post(client, jpeg, webhook_url="https://user:secret@hooks.example.com/h"),
            422,
            "validation-error",
            "must not carry credentials",
        )
        assert "secret" not in str(body["errors"])
        empty_key = client.post(
            "/v1/jobs", files={"image": ("a.jpg", jpeg, "image/jpeg")}, headers={"Idempotency-Key": ""}
        )
        assert_problem(empty_key, 422, "validation-error")
        deep = '{"a": ' * 300 + "1" + "}" * 300
        assert_problem(post(client, jpeg, metadata=deep), 422, "validation-error", "nested 300 levels deep; at most 32")
        assert_problem(post(client, jpeg, metadata='{"x": NaN}'), 422, "validation-error", "NaN is not a JSON number")
        wide = '{"k": "' + "é" * 9000 + '"}'  # 9009 characters, 18009 bytes
        assert_problem(post(client, jpeg, metadata=wide), 422, "validation-error", "18009 bytes of JSON")
        nested = '{"a": [{"b": "[[[{{{"}]}'  # brackets inside strings do not nest
        assert post(client, jpeg, metadata=nested).json()["metadata"] == {"a": [{"b": "[[[{{{"}]}
        assert_problem(
            post(client, jpeg, metadata="[1, 2]"), 422, "validation-error", "metadata: must be a JSON object, not list"
        )
        assert_problem(
            post(client, jpeg, metadata='{"k": "' + "x" * 17000 + '"}'),
            422,
            "validation-error",
            "at most 16384 are allowed",
        )
        assert_problem(post(client, jpeg, webhook_url="ftp://example.com/hook"), 422, "validation-error", "webhook_url")
        body = assert_problem(
            post(client, jpeg, webhook_url="http://127.0.0.1:9/hook"),
            422,
            "webhook-url-not-allowed",
            "127.0.0.1, which is not a public address",
        )
        assert body["errors"][0]["loc"] == ["webhook_url"]
        assert_problem(post(client, jpeg, webhook_url="https://169.254.169.254/x"), 422, "webhook-url-not-allowed")
        assert_problem(post(client, None), 422, "validation-error", "`image` (a file) or as `image_url`")


@pytest.mark.parametrize(
    "fmt,mode,filename",
    [
        ("JPEG", "RGB", "photo.jpg"),
        ("JPEG", "L", "gray.jpg"),
        ("PNG", "RGBA", "cutout.png"),
        ("PNG", "I;16", "deep.png"),
        ("WEBP", "RGB", "photo.webp"),
        ("PNG", "RGB", "named-wrongly.jpg"),
    ],
)
def test_accepted_formats(gateway, fmt, mode, filename):
    data = encode(fmt, mode=mode)
    with gateway.client() as client:
        response = post(client, data, filename=filename, garment="trousers", metadata='{"sku": "T-1"}')
        assert response.status_code == 202, response.text
        job = response.json()
        assert job["status"] == "queued" and job["garment"] == "trousers" and job["metadata"] == {"sku": "T-1"}
        content_type = {"JPEG": "image/jpeg", "PNG": "image/png", "WEBP": "image/webp"}[fmt]
        assert job["artifacts"] == [
            {
                "name": "input_image",
                "content_type": content_type,
                "size": len(data),
                "href": f"{gateway.base_url}/v1/jobs/{job['id']}/artifacts/input_image",  # where it was asked
            }
        ]
        stored = client.get(job["artifacts"][0]["href"])
        assert stored.status_code == 200
        assert stored.headers["content-type"] == content_type and stored.content == data


@pytest.mark.parametrize(
    "name,data",
    [
        ("stray bytes before the end marker", jpeg_with_stray_bytes()),
        ("CMYK", encode("JPEG", mode="CMYK")),
        ("progressive", encode("JPEG", progressive=True)),
    ],
)
def test_jpegs_that_libjpeg_reads_whole_are_accepted(gateway, name, data):
    with gateway.client() as client:
        response = post(client, data)
    assert response.status_code == 202, (name, response.text)
