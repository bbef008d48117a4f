"""Photo checks by content, before any pixel is decoded in full: the format from the magic
bytes, the size from the header, then the coded stream read through as cheaply as the format
allows. The gateway runs them on uploads (as problems), the worker on photos by URL.

A JPEG's coded data is read through at 1/8 scale by libjpeg-turbo (simplejpeg), which reports
data that runs out before the header's size is filled: libjpeg makes that a warning and fills
the missing blocks, which Pillow and OpenCV do not expose, so a 768x1024 photo could claim
6000x6000. simplejpeg needs numpy, which is imported on the first JPEG, not before.
"""

import io
from dataclasses import dataclass

from PIL import Image, ImageFile, JpegImagePlugin, PngImagePlugin, WebPImagePlugin

from services.formats import CONTENT_TYPES, sniff_format

PLUGINS: dict[str, type[ImageFile.ImageFile]] = {
    "JPEG": JpegImagePlugin.JpegImageFile,
    "PNG": PngImagePlugin.PngImageFile,
    "WEBP": WebPImagePlugin.WebPImageFile,
}


class PhotoError(ValueError):
    """A photo that fails a check: the HTTP ``status`` and problem ``kind`` it is answered with."""

    def __init__(self, status: int, kind: str, detail: str) -> None:
        super().__init__(detail)
        self.status, self.kind, self.detail = status, kind, detail


@dataclass(frozen=True)
class ImageInfo:
    format: str  # JPEG, PNG or WEBP
    width: int
    height: int

    @property
    def content_type(self) -> str:
        return CONTENT_TYPES[self.format]


def inspect_photo(data: bytes, field: str, max_pixels: int, min_side: int) -> ImageInfo:
    """Check a photo without decoding more than needed; raise a precise :class:`PhotoError`."""
    if not data:
        raise PhotoError(422, "empty-image", f"{field} is empty (0 bytes)")
    fmt = sniff_format(data)
    if fmt is None:
        raise PhotoError(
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
        raise PhotoError(
            422, "unreadable-image", f"{field} starts like a {fmt} file but its header cannot be read ({exc})"
        ) from None
    width, height = img.size
    if width * height > max_pixels:
        raise PhotoError(
            413,
            "too-many-pixels",
            f"{field} is {width}x{height} = {width * height} pixels; the limit is {max_pixels} pixels",
        )
    if min(width, height) < min_side:
        raise PhotoError(
            422, "image-too-small", f"{field} is {width}x{height}; each side must be at least {min_side} pixels"
        )
    try:
        _check_complete(img, fmt, data)
    except (OSError, SyntaxError, ValueError, EOFError) as exc:
        raise PhotoError(
            422, "truncated-image", f"{field} is a {width}x{height} {fmt} whose data is truncated or corrupt ({exc})"
        ) from None
    return ImageInfo(format=fmt, width=width, height=height)


def _check_complete(img: Image.Image, fmt: str, data: bytes) -> None:
    """Read the whole coded stream as cheaply as the format allows."""
    if fmt == "JPEG":
        import simplejpeg  # numpy with it: not at the gateway's start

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
