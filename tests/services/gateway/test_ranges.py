"""Artifact downloads over real HTTP: HEAD, ETag and If-None-Match, one byte range; and the
range parsing itself."""

import pytest

from services.gateway.ranges import Unsatisfiable, byte_range, etag, matches
from tests.support.images import encode


def test_ranges_are_parsed_as_rfc_9110_says():
    assert byte_range(None, 100) is None and byte_range("bytes=0-9", 100) == (0, 9)
    assert byte_range("bytes=90-", 100) == (90, 99) and byte_range("bytes=-10", 100) == (90, 99)
    assert byte_range("bytes=50-500", 100) == (50, 99) and byte_range("bytes=-500", 100) == (0, 99)
    for whole in ("bytes=0-1,5-9", "items=0-1", "bytes=-", "bytes=a-b"):
        assert byte_range(whole, 100) is None  # served whole
    for bad in ("bytes=100-", "bytes=9-3", "bytes=-0"):
        with pytest.raises(Unsatisfiable):
            byte_range(bad, 100)
    tag = etag("J", "atlas.png", 100, 1)
    assert tag.startswith('"') and tag != etag("J", "atlas.png", 101, 1)
    assert matches(tag, tag) and matches(f'W/{tag}, "x"', tag) and matches("*", tag) and not matches('"x"', tag)


def test_an_artifact_answers_head_conditional_and_ranged_requests(gateway):
    data = encode("PNG", (400, 500))
    with gateway.client() as client:
        job = client.post("/v1/jobs", files={"image": ("a.png", data)}, data={"garment": "top"}).json()
        url = f"/v1/jobs/{job['id']}/artifacts/input_image"
        whole = client.get(url)
        tag = whole.headers["etag"]
        assert whole.status_code == 200 and whole.content == data and whole.headers["accept-ranges"] == "bytes"
        head = client.head(url)
        assert head.status_code == 200 and head.content == b"" and head.headers["content-length"] == str(len(data))
        assert head.headers["etag"] == tag and head.headers["content-type"] == "image/png"
        assert client.get(url, headers={"If-None-Match": tag}).status_code == 304
        assert client.get(url, headers={"If-None-Match": '"other"'}).status_code == 200
        part = client.get(url, headers={"Range": "bytes=10-19"})
        assert part.status_code == 206 and part.content == data[10:20]
        assert part.headers["content-range"] == f"bytes 10-19/{len(data)}"
        tail = client.get(url, headers={"Range": "bytes=-8"})
        assert tail.status_code == 206 and tail.content == data[-8:]
        past = client.get(url, headers={"Range": f"bytes={len(data)}-"})
        assert past.status_code == 416 and past.headers["content-range"] == f"bytes */{len(data)}"
        assert past.headers["content-type"] == "application/problem+json"
        assert client.head(f"/v1/jobs/{job['id']}/artifacts/atlas.png").status_code == 404
