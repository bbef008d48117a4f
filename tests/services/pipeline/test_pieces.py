import numpy as np

from api_schemas.garments import SegmentationClass as C
from services.pipeline.pieces import merge_pieces

FABRIC, JACKET = (200, 60, 60), (40, 40, 160)


def _scene(patch_rows: slice, patch_cols: slice, color=FABRIC, top_rows=slice(10, 40)):
    """A 64x48 parse grid: a top over ``top_rows`` with an ``other`` patch; the photo twice the
    grid's size, the patch in ``color``."""
    labels = np.zeros((64, 48), int)
    labels[top_rows, 8:40] = C.top
    labels[patch_rows, patch_cols] = C.other
    image = np.full((128, 96, 3), 230, np.uint8)
    image[np.kron(labels == C.top, np.ones((2, 2), bool))] = FABRIC
    image[np.kron(labels == C.other, np.ones((2, 2), bool))] = color
    parse = np.eye(6, dtype=np.float32)[labels].transpose(2, 0, 1) * 4
    return image, parse


def test_a_patch_of_the_garments_own_fabric_inside_it_goes_to_it():
    image, parse = _scene(slice(18, 28), slice(16, 30))
    merged = merge_pieces(image, parse)
    assert (merged.argmax(axis=0)[18:28, 16:30] == C.top).all()
    assert (parse.argmax(axis=0)[18:28, 16:30] == C.other).all()  # the input is left as it was


def test_a_patch_of_another_colour_stays_other():
    image, parse = _scene(slice(18, 28), slice(16, 30), color=JACKET)
    assert (merge_pieces(image, parse).argmax(axis=0)[18:28, 16:30] == C.other).all()


def test_a_patch_below_the_garment_stays_other():
    image, parse = _scene(slice(40, 60), slice(10, 38))  # a skirt of the top's colour
    assert (merge_pieces(image, parse).argmax(axis=0)[40:60, 10:38] == C.other).all()


def test_a_patch_larger_than_the_garment_stays_other():
    image, parse = _scene(slice(14, 40), slice(8, 40), top_rows=slice(10, 16))
    labels = merge_pieces(image, parse).argmax(axis=0)
    assert (labels[16:40, 8:40] == C.other).all() and (labels[10:14, 8:40] == C.top).all()


def test_a_parse_without_garments_is_unchanged():
    image, parse = _scene(slice(18, 28), slice(16, 30), top_rows=slice(0, 0))
    assert np.array_equal(merge_pieces(image, parse), parse)
