"""Upload checks: the body-size limit while the body streams in, and photo validation by
content (``services.photos``: format from the magic bytes, size from the header before any
pixel is decoded), answered as problems. The pipeline decodes the photo later, in a worker.
"""

import asyncio

from starlette.requests import Request
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from services.gateway.problems import ProblemError, problem_response
from services.photos import ImageInfo, PhotoError, inspect_photo

DRAIN_FACTOR = 4  # read (and drop) up to this many limits of an oversized body so the client sees the 413
DRAIN_S = 5.0  # and for at most this long: a client that declares a large body and sends nothing is not waited on


class BodyLimitMiddleware:
    """Answer 413 for a request body over ``max_bytes``, from ``Content-Length`` when it is
    given, else by counting the chunks as they arrive (the body is never buffered here)."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    def _error(self, size: str) -> ProblemError:
        return ProblemError(413, "body-too-large", f"the request body is {size}; the limit is {self.max_bytes} bytes")

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_bytes:
            await self._drain(receive, int(declared))
            error = self._error(f"{int(declared)} bytes")
            await problem_response(Request(scope), 413, error.detail, error.kind)(scope, receive, send)
            return
        received = 0

        async def limited() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    await self._drain(receive, received)
                    raise self._error(f"more than {self.max_bytes} bytes")
            return message

        await self.app(scope, limited, send)

    async def _drain(self, receive: Receive, already: int) -> None:
        """Read the rest of a refused body (bounded): a client that is still sending would
        otherwise see a reset connection instead of the answer."""
        total = already
        deadline = asyncio.get_running_loop().time() + DRAIN_S
        message: Message = {"more_body": True}
        while message.get("more_body") and total < DRAIN_FACTOR * self.max_bytes:
            try:
                message = await asyncio.wait_for(receive(), deadline - asyncio.get_running_loop().time())
            except TimeoutError:
                return
            if message["type"] != "http.request":
                return
            total += len(message.get("body", b""))


def inspect_image(data: bytes, field: str, max_pixels: int, min_side: int) -> ImageInfo:
    """Check an uploaded photo (:func:`services.photos.inspect_photo`); raise a precise problem."""
    try:
        return inspect_photo(data, field, max_pixels, min_side)
    except PhotoError as exc:
        raise ProblemError(exc.status, exc.kind, exc.detail) from None
