"""Photo decoding for the pipeline: bytes -> RGB ``(h, w, 3) uint8``.

By content, not by name: JPEG, PNG and WebP. EXIF orientation applied; alpha composited on
white (product shots often come cut out); grayscale expanded; 16-bit scaled to 8. The pixel
limit is checked from the header, before the pixels are decoded.
"""

import io

import numpy as np
from PIL import Image, ImageOps

FORMATS = ("JPEG", "PNG", "WEBP")


class ImageError(ValueError):
    """The bytes are not a photo we accept; the message says why."""


def decode_image(data: bytes, *, max_pixels: int, min_side: int) -> np.ndarray:
    """Decode a photo to RGB ``(h, w, 3) uint8``, upright. The limits come from the caller
    (the service's ``Settings``, which the gateway checks too)."""
    if not data:
        raise ImageError("the image is empty")
    try:
        with Image.open(io.BytesIO(data), formats=FORMATS) as img:
            w, h = img.size
            if w * h > max_pixels:
                raise ImageError(f"the image has {w}x{h} = {w * h} pixels, more than the limit of {max_pixels}")
            if min(w, h) < min_side:
                raise ImageError(f"the image is {w}x{h}; each side must be at least {min_side} pixels")
            img.load()
            return to_rgb(ImageOps.exif_transpose(img))
    except ImageError:
        raise
    except (OSError, SyntaxError, ValueError, Image.DecompressionBombError) as exc:
        raise ImageError(f"not a readable JPEG, PNG or WebP image ({exc})") from exc


def to_rgb(img: Image.Image) -> np.ndarray:
    """Any PIL mode to RGB ``(h, w, 3) uint8``; transparency composited on white."""
    if img.mode in ("I;16", "I;16B", "I;16L", "I"):
        # Integers only: a float64 copy of a 40 MP 16-bit scan weighs 320 MB.
        a = np.clip(np.asarray(img), 0, 65535).astype(np.uint32)
        if a.max() > 255 or img.mode.startswith("I;16"):
            a = (a * 255 + 32767) // 65535  # a / 257, rounded
        return np.repeat(a.astype(np.uint8)[..., None], 3, axis=2)
    if img.mode == "P":
        img = img.convert("RGBA" if "transparency" in img.info else "RGB")
    if img.mode in ("RGBA", "LA", "PA") or (img.mode == "RGB" and "transparency" in img.info):
        rgba = img.convert("RGBA")
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        return np.asarray(Image.alpha_composite(white, rgba).convert("RGB")).copy()
    return np.asarray(img.convert("RGB")).copy()


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of an RGB ``(h, w, 3)`` or single-channel ``(h, w)`` uint8 array."""
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG", compress_level=1)  # fast; about 10% larger than level 6
    return buffer.getvalue()
