import numpy as np

from services.benchmarks.pipeline import square_photo


def test_a_photo_is_widened_to_a_square_with_its_edge_columns():
    photo = np.random.default_rng(0).integers(0, 256, (40, 29, 3), dtype=np.uint8)
    square = square_photo(photo)
    assert square.shape == (40, 40, 3)
    assert (square[:, 5:34] == photo).all()
    assert (square[:, :5] == photo[:, :1]).all() and (square[:, 34:] == photo[:, -1:]).all()
