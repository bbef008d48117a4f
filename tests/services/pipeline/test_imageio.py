import io

import numpy as np
import pytest
from PIL import Image

from services.pipeline.imageio import ImageError, decode_image, encode_png

LIMITS = {"max_pixels": 1_000_000, "min_side": 64}


def decode(data: bytes, **limits: int):
    return decode_image(data, **(LIMITS | limits))


def encoded(img: Image.Image, fmt: str, **kw) -> bytes:
    buf = io.BytesIO()
    img.save(buf, format=fmt, **kw)
    return buf.getvalue()


def test_formats_by_content():
    rgb = Image.fromarray(np.full((80, 100, 3), (10, 120, 240), np.uint8))
    for fmt in ("JPEG", "PNG", "WEBP"):
        out = decode(encoded(rgb, fmt))
        assert out.shape == (80, 100, 3) and out.dtype == np.uint8
        assert np.abs(out.astype(int) - (10, 120, 240)).max() < 12
    with pytest.raises(ImageError, match="not a readable"):
        decode(encoded(rgb, "GIF"))
    with pytest.raises(ImageError, match="empty"):
        decode(b"")
    with pytest.raises(ImageError, match="not a readable"):
        decode(b"\x89PNG\r\n\x1a\n truncated")


def test_exif_orientation_is_applied():
    img = Image.fromarray(np.zeros((80, 120, 3), np.uint8))
    exif = Image.Exif()
    exif[0x0112] = 6  # rotate 90 degrees clockwise to display
    assert decode(encoded(img, "JPEG", exif=exif)).shape == (120, 80, 3)


def test_alpha_grayscale_and_16_bit():
    rgba = np.zeros((70, 70, 4), np.uint8)
    rgba[..., 0] = 255
    rgba[:35, :, 3] = 255  # top half opaque red, bottom half transparent
    out = decode(encoded(Image.fromarray(rgba), "PNG"))
    assert out[10, 10].tolist() == [255, 0, 0] and out[60, 10].tolist() == [255, 255, 255]
    gray = decode(encoded(Image.fromarray(np.full((70, 70), 77, np.uint8)), "PNG"))
    assert gray.shape == (70, 70, 3) and (gray == 77).all()
    deep = Image.fromarray(np.full((70, 70), 65535 // 2, np.uint16))
    assert abs(int(decode(encoded(deep, "PNG"))[0, 0, 0]) - 127) <= 1


def test_pixel_limit_is_checked_before_decoding_and_tiny_images_refused():
    big = encoded(Image.new("RGB", (400, 300)), "PNG")
    with pytest.raises(ImageError, match="120000 pixels, more than the limit of 100000"):
        decode(big, max_pixels=100_000)
    with pytest.raises(ImageError, match="20x300; each side must be at least 64"):
        decode(encoded(Image.new("RGB", (20, 300)), "PNG"))
    assert decode(encoded(Image.new("RGB", (20, 300)), "PNG"), min_side=20).shape == (300, 20, 3)


def test_png_round_trip():
    a = np.random.default_rng(0).integers(0, 255, (30, 40, 3), dtype=np.uint8)
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(encode_png(a)))), a)
