"""Small test textures and hole shapes for the inpainting tests."""

import cv2
import numpy as np


def checks(shape=(150, 170), period=14, seed=0) -> np.ndarray:
    """A two-colour check pattern with a little periodic texture inside each square."""
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    on = ((yy // (period // 2)) + (xx // (period // 2))) % 2 == 1
    image = np.where(on[..., None], (200, 40, 40), (30, 60, 170)).astype(np.int16)
    image += (((yy % period) * 3 + (xx % period)) % 7)[..., None]  # repeats with the squares
    return image.astype(np.uint8)


def blob_hole(shape, center, radius) -> np.ndarray:
    hole = np.zeros(shape, np.uint8)
    cv2.circle(hole, center, radius, 1, -1)
    return hole.astype(bool)
