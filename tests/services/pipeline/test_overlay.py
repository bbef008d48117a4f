"""The overlay picture: classes tinted in, background untouched, landmarks marked."""

import numpy as np

from services.pipeline.overlay import CLASS_COLORS, VISIBLE, draw_overlay


def test_classes_are_tinted_background_kept_and_visible_landmarks_drawn():
    image = np.full((600, 400, 3), 100, np.uint8)
    segmentation = np.zeros((600, 400), np.uint8)
    segmentation[300:, :200] = 1
    segmentation[300:, 200:] = 9  # an id past the palette takes its last colour
    out = draw_overlay(image, segmentation, {"tshirt": np.array([[50.0, 50.0, 2.0], [350.0, 50.0, 0.0]])})
    assert out.shape == image.shape and out.dtype == np.uint8
    assert (out[310:, 10:190] == np.round(0.55 * 100 + 0.45 * CLASS_COLORS[1])).all()
    assert (out[310:, 210:390] == np.round(0.55 * 100 + 0.45 * CLASS_COLORS[-1])).all()
    assert (out[100:290] == 100).all()  # background rows, no landmark there
    assert (out[50, 50] == VISIBLE).all() and (out[50, 350] == 100).all()  # an absent one is skipped
    assert (image == 100).all()  # the photo itself is not written to
