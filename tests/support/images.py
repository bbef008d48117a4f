"""Small photos and broken files, made in memory, for the upload tests."""

import io
import struct
import zlib

import numpy as np
from PIL import Image


def encode(fmt: str, size: tuple[int, int] = (240, 320), mode: str = "RGB", **save: object) -> bytes:
    """A noisy picture (so that codecs produce real data) in ``fmt``."""
    rng = np.random.default_rng(0)
    w, h = size
    if mode == "I;16":
        img = Image.fromarray(rng.integers(0, 65535, (h, w), dtype=np.uint16))
    else:
        bands = len(mode) if mode not in ("L", "P") else 1
        pixels = rng.integers(0, 255, (h, w, bands) if bands > 1 else (h, w), dtype=np.uint8)
        img = Image.fromarray(pixels, mode="RGBA" if mode == "RGBA" else None).convert(mode)
    buffer = io.BytesIO()
    img.save(buffer, fmt, **save)
    return buffer.getvalue()


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_header_only(width: int, height: int) -> bytes:
    """A valid PNG structure declaring ``width`` x ``height`` with a token of pixel data:
    a decompression bomb as far as the header is concerned."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(b"\0" * 64)) + _chunk(b"IEND", b"")
    )


def jpeg_claiming(width: int, height: int, size: tuple[int, int] = (640, 480), **save: object) -> bytes:
    """A whole ``size`` JPEG whose frame header claims ``width`` x ``height``: its coded data
    runs out long before that many pixels."""
    data = bytearray(encode("JPEG", size, **save))
    sof = next(i for i in range(2, len(data) - 1) if data[i] == 0xFF and data[i + 1] in (0xC0, 0xC1, 0xC2))
    data[sof + 5 : sof + 9] = struct.pack(">HH", height, width)
    return bytes(data)


def jpeg_with_stray_bytes(size: tuple[int, int] = (240, 320)) -> bytes:
    """A whole JPEG with junk before its quantization tables: libjpeg warns about "extraneous
    bytes before marker" and decodes every pixel, as it does for many real photos."""
    data = encode("JPEG", size)
    tables = data.index(b"\xff\xdb")
    return data[:tables] + b"\x00\x17\x2a" + data[tables:]
