"""The API docs pages load their scripts from the gateway itself, never from a CDN."""

import re


def test_docs_pages_name_only_local_assets_and_those_are_served(gateway):
    with gateway.client(None) as client:
        for page in ("/docs", "/redoc"):
            html = client.get(page).text
            sources = re.findall(r'(?:src|href)="([^"]+)"', html)
            assert sources and all(s.startswith(("/docs/assets/", "/openapi.json")) for s in sources), sources
            for source in sources:
                if source.startswith("/docs/assets/"):
                    assert client.get(source).status_code == 200, source
        missing = client.get("/docs/assets/nothing.js")
        assert missing.status_code == 404 and missing.headers["content-type"] == "application/problem+json"
