"""Photo formats by content (magic bytes), shared by the gateway's upload checks and the
worker's photos by URL; no imaging library needed."""

CONTENT_TYPES = {"JPEG": "image/jpeg", "PNG": "image/png", "WEBP": "image/webp"}


def sniff_format(data: bytes) -> str | None:
    """The format named by the file's magic bytes (``JPEG``, ``PNG``, ``WEBP``), or None."""
    if data.startswith(b"\xff\xd8\xff"):
        return "JPEG"
    if data.startswith(b"\x89PNG\r\n\x1a\n"):
        return "PNG"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "WEBP"
    return None
