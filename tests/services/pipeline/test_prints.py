"""Print masks on drawn garments: a placed print is found, all-over patterns and colour
blocks are fabric."""

import cv2
import numpy as np
import pytest

from services.pipeline.prints import print_mask


def shirt(fabric: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A 320x240 photo of a garment shape filled with ``fabric (320, 240, 3)`` on grey, with
    soft shading from the left, and its mask."""
    mask = np.zeros((320, 240), np.uint8)
    cv2.rectangle(mask, (50, 40), (190, 300), 1, -1)
    cv2.rectangle(mask, (10, 40), (230, 110), 1, -1)  # sleeves
    shade = np.linspace(0.8, 1.05, 240)[None, :, None]
    photo = np.where(mask[..., None] > 0, np.clip(fabric * shade, 0, 255), 128).astype(np.uint8)
    return photo, mask > 0


def stripes() -> np.ndarray:
    out = np.full((320, 240, 3), (200, 40, 40), np.float64)
    out[(np.arange(320) // 12) % 2 == 1] = (240, 240, 230)
    return out


def test_a_chest_print_is_found_and_the_fabric_is_not():
    fabric = np.full((320, 240, 3), (40, 90, 200), np.uint8)
    cv2.circle(fabric, (120, 130), 28, (250, 220, 30), -1)
    cv2.putText(fabric, "LOGO", (80, 200), cv2.FONT_HERSHEY_SIMPLEX, 0.9, (20, 20, 20), 2)
    photo, mask = shirt(fabric.astype(np.float64))
    printed = print_mask(photo, mask)
    yy, xx = np.mgrid[:320, :240]
    assert printed[np.hypot(xx - 120, yy - 130) < 26].all()
    assert printed[185:200, 85:150].mean() > 0.5  # the word, its letters' gaps closed
    assert not printed[260:300, 60:180].any() and not printed[50:100, 15:45].any()
    assert not printed[~mask].any()


@pytest.mark.parametrize("name", ["stripes", "colour block", "solid"])
def test_all_over_fabrics_have_no_print(name):
    fabric = {
        "stripes": stripes(),
        "colour block": np.where(np.arange(320)[:, None, None] < 150, (30, 160, 60), (230, 230, 210)).astype(float)
        * np.ones((1, 240, 1)),
        "solid": np.full((320, 240, 3), (180, 30, 90), np.float64),
    }[name]
    photo, mask = shirt(fabric)
    assert print_mask(photo, mask).mean() < 0.01


def test_bad_shapes_and_tiny_garments():
    photo, mask = shirt(stripes())
    with pytest.raises(ValueError, match=r"garment mask \(10, 10\) does not match photo \(320, 240\)"):
        print_mask(photo, np.ones((10, 10), bool))
    tiny = np.zeros_like(mask)
    tiny[:5, :5] = True
    assert not print_mask(photo, tiny).any()


def test_a_large_photo_is_searched_shrunk_and_answered_at_its_own_size():
    fabric = np.full((320, 240, 3), (40, 90, 200), np.uint8)
    cv2.circle(fabric, (120, 130), 28, (250, 220, 30), -1)
    photo, mask = shirt(fabric.astype(np.float64))
    big = cv2.resize(photo, (960, 1280), interpolation=cv2.INTER_LINEAR)
    big_mask = cv2.resize(mask.astype(np.uint8), (960, 1280), interpolation=cv2.INTER_NEAREST) > 0
    printed = print_mask(big, big_mask)
    assert printed.shape == big_mask.shape and not printed[~big_mask].any()
    yy, xx = np.mgrid[:1280, :960]
    assert printed[np.hypot(xx - 480, yy - 520) < 104].all()
    assert not printed[np.hypot(xx - 480, yy - 520) > 140].any()
