import numpy as np

from api_schemas.garments import SegmentationClass as C
from services.pipeline.hem import reclaim_hem

TOP, TROUSERS, SKIN = (200, 60, 60), (40, 40, 160), (225, 180, 150)


def _scene(bottom_color=TROUSERS, hem_color=TOP, hem_rows=slice(30, 38)):
    """A 64x48 parse grid: a top over rows 8-38 of which the parse calls ``hem_rows`` bottom,
    trousers below to row 62; the photo twice the grid's size, the hem in ``hem_color``."""
    labels = np.zeros((64, 48), int)
    labels[8:38, 8:40] = C.top
    labels[38:62, 10:38] = C.bottom
    labels[hem_rows, 8:40] = C.bottom
    image = np.full((128, 96, 3), 230, np.uint8)
    color = np.zeros((64, 48, 3), np.uint8) + 230
    color[8:38, 8:40] = TOP
    color[hem_rows, 8:40] = hem_color
    color[38:62, 10:38] = bottom_color
    image[:] = np.kron(color, np.ones((2, 2, 1), np.uint8))
    parse = np.eye(6, dtype=np.float32)[labels].transpose(2, 0, 1) * 4
    return image, parse


def test_a_hem_of_the_tops_fabric_called_bottom_goes_to_the_top():
    image, parse = _scene()
    labels = reclaim_hem(image, parse).argmax(axis=0)
    assert (labels[30:38, 8:40] == C.top).all()
    assert (labels[40:62, 10:38] == C.bottom).all()
    assert (parse.argmax(axis=0)[30:38, 8:40] == C.bottom).all()  # the input is left as it was


def test_the_bottoms_own_fabric_stays_bottom():
    image, parse = _scene(hem_color=TROUSERS)  # the parse's boundary is right
    assert np.array_equal(reclaim_hem(image, parse).argmax(axis=0), parse.argmax(axis=0))


def test_fabrics_of_one_colour_are_left_alone():
    image, parse = _scene(bottom_color=TOP)  # black on black: the colours cannot tell
    assert np.array_equal(reclaim_hem(image, parse), parse)


def test_a_parse_without_a_bottom_is_unchanged():
    image, parse = _scene(hem_rows=slice(0, 0))
    parse[C.bottom] = 0
    assert np.array_equal(reclaim_hem(image, parse), parse)


def test_cells_of_another_colour_between_them_stay_bottom():
    image, parse = _scene(hem_color=SKIN)  # a belt or bare midriff: neither fabric
    labels = reclaim_hem(image, parse).argmax(axis=0)
    assert (labels[30:38, 8:40] == C.bottom).all()
