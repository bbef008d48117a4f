"""uvicorn's HTTP protocol (httptools), answering the requests it cannot parse itself with an
RFC 9457 problem like every other error, instead of its own ``text/plain`` 400. Served with
``uvicorn --http services.gateway.protocol:ProblemHttpToolsProtocol``."""

import json

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

from services.gateway.problems import MEDIA_TYPE, TYPE_PREFIX

PROTOCOL = "services.gateway.protocol:ProblemHttpToolsProtocol"


def bad_request(msg: str) -> bytes:
    """The whole answer to an unparsable request: status line, headers, problem, and close."""
    problem = {"type": TYPE_PREFIX + "bad-request", "title": "Bad Request", "status": 400, "detail": msg}
    body = json.dumps(problem).encode()
    head = f"HTTP/1.1 400 Bad Request\r\ncontent-type: {MEDIA_TYPE}\r\ncontent-length: {len(body)}\r\n"
    return (head + "connection: close\r\n\r\n").encode("ascii") + body


class ProblemHttpToolsProtocol(HttpToolsProtocol):
    def send_400_response(self, msg: str) -> None:
        self.transport.write(bad_request(msg))
        self.transport.close()
