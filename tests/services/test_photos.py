"""Photo checks without HTTP: the error carries the status, kind and the bad value."""

import pytest

from services.photos import PhotoError, inspect_photo
from tests.support.images import encode, jpeg_claiming, jpeg_with_stray_bytes


def test_a_whole_photo_passes_with_its_size():
    info = inspect_photo(encode("JPEG", (320, 240)), "image", 40_000_000, 64)
    assert (info.format, info.width, info.height, info.content_type) == ("JPEG", 320, 240, "image/jpeg")
    assert inspect_photo(jpeg_with_stray_bytes(), "image", 40_000_000, 64).width == 240


@pytest.mark.parametrize(
    "data,status,kind,fragment",
    [
        (jpeg_claiming(6000, 6000), 422, "truncated-image", "photo is a 6000x6000 JPEG whose data is truncated"),
        (jpeg_claiming(9000, 9000), 413, "too-many-pixels", "9000x9000 = 81000000 pixels"),
        (encode("PNG", (40, 40)), 422, "image-too-small", "40x40"),
    ],
)
def test_bad_photos(data, status, kind, fragment):
    with pytest.raises(PhotoError) as caught:
        inspect_photo(data, "photo", 40_000_000, 64)
    assert (caught.value.status, caught.value.kind) == (status, kind)
    assert fragment in caught.value.detail
