"""Upload checks: the body-size limit while the body streams in, and photo validation by
content (format from the magic bytes, size from the header before any pixel is decoded).

Pillow reads headers here; the pipeline decodes the photo later, in a worker. A JPEG's coded
data is read through at 1/8 scale by libjpeg-turbo (simplejpeg), which reports the data that
runs out before the header's size is filled: libjpeg makes that a warning and fills the missing
blocks, which Pillow and OpenCV do not expose, so a 768x1024 photo could claim 6000x6000.
"""

import asyncio
import io
from dataclasses import dataclass

import simplejpeg
from PIL import Image, ImageFile, JpegImagePlugin, PngImagePlugin, WebPImagePlugin
from starlette.requests import Request
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from services.formats import CONTENT_TYPES, sniff_format
from services.gateway.problems import ProblemError, problem_response

PLUGINS: dict[str, type[ImageFile.ImageFile]] = {
    "JPEG": JpegImagePlugin.JpegImageFile,
    "PNG": PngImagePlugin.PngImageFile,
    "WEBP": WebPImagePlugin.WebPImageFile,
}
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


@dataclass(frozen=True)
class ImageInfo:
    format: str  # JPEG, PNG or WEBP
    width: int
    height: int

    @property
    def content_type(self) -> str:
        return CONTENT_TYPES[self.format]


def inspect_image(data: bytes, field: str, max_pixels: int, min_side: int) -> ImageInfo:
    """Check an uploaded photo without decoding more than needed; raise a precise problem."""
    if not data:
        raise ProblemError(422, "empty-image", f"{field} is empty (0 bytes)")
    fmt = sniff_format(data)
    if fmt is None:
        raise ProblemError(
            415,
            "unsupported-image-format",
            f"{field} is not a JPEG, PNG or WebP image by its content (first bytes: "
            f"{data[:8].hex(' ')}); the file name and declared type are not used",
        )
    try:
        # The plugin class reads the header only, without Image.open's own bomb check:
        # the limit below is ours and its message is precise.
        img = PLUGINS[fmt](io.BytesIO(data))
    except (OSError, SyntaxError, ValueError, EOFError) as exc:
        raise ProblemError(
            422, "unreadable-image", f"{field} starts like a {fmt} file but its header cannot be read ({exc})"
        ) from None
    width, height = img.size
    if width * height > max_pixels:
        raise ProblemError(
            413,
            "too-many-pixels",
            f"{field} is {width}x{height} = {width * height} pixels; the limit is {max_pixels} pixels",
        )
    if min(width, height) < min_side:
        raise ProblemError(
            422, "image-too-small", f"{field} is {width}x{height}; each side must be at least {min_side} pixels"
        )
    try:
        _check_complete(img, fmt, data)
    except (OSError, SyntaxError, ValueError, EOFError) as exc:
        raise ProblemError(
            422, "truncated-image", f"{field} is a {width}x{height} {fmt} whose data is truncated or corrupt ({exc})"
        ) from None
    return ImageInfo(format=fmt, width=width, height=height)


def _check_complete(img: Image.Image, fmt: str, data: bytes) -> None:
    """Read the whole coded stream as cheaply as the format allows."""
    if fmt == "JPEG":
        try:  # DCT scaling: 1/64 of the pixels
            simplejpeg.decode_jpeg(data, "GRAY", min_height=img.size[1] // 8, min_width=img.size[0] // 8, strict=True)
            return
        except ValueError as exc:
            if "premature end" in str(exc).lower():  # the data ran out: truncated, or a header that lies
                raise
            # Any other recoverable warning (stray bytes between markers, say) is common in
            # real photos and harmless; Pillow judges those, and what libjpeg-turbo cannot read.
        img.draft("RGB", (max(1, img.size[0] // 8), max(1, img.size[1] // 8)))
        img.load()
    elif fmt == "PNG":
        img.verify()  # every chunk's CRC, through IEND, without inflating the pixels
    else:
        img.load()
