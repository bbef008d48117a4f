"""The overlay picture: a photo with its segmentation tinted in and its landmarks marked."""

from collections.abc import Mapping

import cv2
import numpy as np

from services.pipeline.atlas import put

# One colour per segmentation class of the design (RGB).
CLASS_COLORS = np.array(
    [[0, 0, 0], [230, 60, 60], [60, 90, 230], [230, 200, 160], [120, 60, 20], [60, 200, 60]], np.uint8
)
VISIBLE, OCCLUDED = (40, 255, 40), (255, 60, 200)
# Class id -> colour as an OpenCV lookup table (ids past the last class take its colour): a
# third of the time of indexing CLASS_COLORS with the class map.
_CLASS_LUT = CLASS_COLORS[np.minimum(np.arange(256), len(CLASS_COLORS) - 1)].reshape(256, 1, 3)


def draw_overlay(image: np.ndarray, segmentation: np.ndarray, landmarks: Mapping[object, np.ndarray]) -> np.ndarray:
    """``image (h, w, 3) uint8`` tinted by ``segmentation (h, w)`` class ids, with each
    garment's landmarks ``(l, >=3)`` (x, y, visibility, ...) drawn: green visible,
    magenta occluded, absent ones skipped."""
    # uint8 (OpenCV's weighted sum), a band of rows at a time: float copies of a 16 MP photo
    # weighed 0.9 GB, and whole-photo temporaries were most of a worker's peak on a large photo.
    tinted = np.ascontiguousarray(image).copy()
    for top in range(0, image.shape[0], 256):
        rows = slice(top, top + 256)
        classes = np.ascontiguousarray(segmentation[rows], np.uint8)
        colours = cv2.LUT(cv2.merge([classes, classes, classes]), _CLASS_LUT)
        blend = cv2.addWeighted(np.ascontiguousarray(image[rows]), 0.55, colours, 0.45, 0.0)
        put(tinted[rows], blend, classes > 0)
    radius = max(3, round(max(image.shape[:2]) / 200))
    for pts in landmarks.values():
        for x, y, v, *_ in np.asarray(pts):
            if v > 0 and np.isfinite(x) and np.isfinite(y):
                centre = (int(x), int(y))
                cv2.circle(tinted, centre, radius, VISIBLE if v == 2 else OCCLUDED, -1, cv2.LINE_AA)
                cv2.circle(tinted, centre, radius, (0, 0, 0), 1, cv2.LINE_AA)
    return tinted
