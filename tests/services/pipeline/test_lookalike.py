import cv2
import numpy as np

from api_schemas.garments import SegmentationClass as S
from services.pipeline.lookalike import lookalikes, relabel_lookalikes

SKIN, HAIR, FABRIC = (205, 150, 125), (40, 28, 20), (40, 70, 160)


def lookalike_mask(photo: np.ndarray, seg: np.ndarray, garment: np.ndarray) -> np.ndarray:
    """Every lookalike of ``garment``, whatever it looks like."""
    return np.logical_or.reduce([*lookalikes(photo, seg, garment).values(), np.zeros(garment.shape, bool)])


def _photo(garment_colour=FABRIC):
    """A 200 x 160 photo: a face and neck of skin above a top, hair at the side; the parse
    calls the top's upper 20 rows garment though they are the neck's skin, and a skin-coloured
    print sits inside the top."""
    rng = np.random.default_rng(0)
    photo = np.full((200, 160, 3), 245, np.float64)
    seg = np.zeros((200, 160), np.uint8)
    photo[10:80, 50:110], seg[10:70, 50:110] = SKIN, S.skin  # face and neck; 70-80 is the parse's error
    photo[10:70, 110:125], seg[10:70, 110:125] = HAIR, S.hair
    photo[80:190, 30:130], seg[70:190, 30:130] = garment_colour, S.top
    photo[120:140, 70:90] = SKIN  # a print in the skin's colour, inside the garment
    photo[70:110, 110:122] = HAIR  # a lock of hair over the top, from the hair above
    photo += rng.normal(0, 3, photo.shape)
    return np.clip(photo, 0, 255).astype(np.uint8), seg


def test_a_neck_called_garment_is_found_and_a_print_of_its_colour_is_not():
    photo, seg = _photo()
    found = lookalike_mask(photo, seg, seg == S.top)
    neck = np.zeros_like(found)
    neck[70:80, 50:110] = True
    assert found[neck].mean() > 0.95  # the neck's skin that the parse called top
    assert not found[120:140, 70:90].any()  # the print does not join the garment's outside
    assert found[72:108, 111:121].mean() > 0.95  # the lock
    found[70:110, 110:122] = False
    assert not found[85:190].any()  # and the fabric stays


def test_a_garment_the_colour_of_the_skin_is_left_alone():
    photo, seg = _photo(garment_colour=SKIN)
    found = lookalike_mask(photo, seg, seg == S.top)[:, :108]  # the lock of hair aside
    assert found[seg[:, :108] == S.top].mean() < 0.02 and not found[90:].any()  # the fabric is as near as the skin


def test_hair_over_a_garment_of_its_colour_is_left_to_the_parse():
    photo, seg = _photo(garment_colour=HAIR)
    found = lookalike_mask(photo, seg, seg == S.top)
    assert not found[90:].any()


def test_without_skin_or_hair_in_the_parse_nothing_is_found():
    photo, seg = _photo()
    seg[np.isin(seg, [S.skin, S.hair])] = S.background
    assert not lookalike_mask(photo, seg, seg == S.top).any()
    assert not lookalike_mask(photo, seg, np.zeros(seg.shape, bool)).any()


def test_relabelling_gives_each_lookalike_the_class_it_looks_like():
    photo, seg = _photo()
    out = relabel_lookalikes(photo, seg)
    assert (out[72:78, 55:105] == S.skin).mean() > 0.95  # the neck
    assert (out[75:105, 112:120] == S.hair).mean() > 0.9  # the lock of hair
    assert (out[120:140, 70:90] == S.top).all()  # the print stays
    assert np.array_equal(out[112:, :108], seg[112:, :108]) and (seg[72:78, 55:105] == S.top).all()


def test_a_garment_too_small_for_a_colour_model_is_left_alone():
    photo, seg = _photo()
    tiny = np.zeros(seg.shape, bool)
    tiny[150:160, 40:50] = True
    assert lookalikes(photo, seg, tiny) == {}


def test_a_large_photo_is_judged_at_the_working_size_with_the_same_result():
    photo, seg = _photo()
    big = (640, 800)  # 4x: above lookalike.WORK_SIDE
    photo4 = cv2.resize(photo, big, interpolation=cv2.INTER_NEAREST)
    seg4 = cv2.resize(seg, big, interpolation=cv2.INTER_NEAREST)
    found = lookalike_mask(photo4, seg4, seg4 == S.top)
    assert found.shape == seg4.shape and not (found & (seg4 != S.top)).any()
    assert found[290:310, 220:420].mean() > 0.9 and not found[450:].any()


def _hands_photo(fabric=(30, 50, 120)):
    """A 200 x 160 photo: a face of skin, a long-sleeved top down to row 100, trousers below;
    the parse calls a hand at the end of the sleeve (rows 100-125) and a hand in the middle of a
    leg (rows 150-170), both of skin, trousers, and a skin-coloured print sits inside the top."""
    rng = np.random.default_rng(1)
    photo = np.full((200, 160, 3), 245, np.float64)
    seg = np.zeros((200, 160), np.uint8)
    photo[5:40, 60:100], seg[5:40, 60:100] = SKIN, S.skin
    photo[40:100, 20:140], seg[40:100, 20:140] = FABRIC, S.top
    photo[100:200, 40:120], seg[100:200, 40:120] = fabric, S.bottom
    photo[100:125, 42:56] = SKIN  # below the sleeve, inside the trousers' parse
    photo[150:170, 70:90] = SKIN  # on the thigh, away from every other class
    photo[60:80, 70:90] = SKIN  # the top's print
    photo += rng.normal(0, 3, photo.shape)
    return np.clip(photo, 0, 255).astype(np.uint8), seg


def test_a_hand_over_the_trousers_is_skin_though_it_touches_no_skin():
    photo, seg = _hands_photo()
    out = relabel_lookalikes(photo, seg)
    assert (out[102:123, 44:54] == S.skin).mean() > 0.9  # beside the sleeve
    assert (out[152:168, 72:88] == S.skin).mean() > 0.9  # a bottom's region large enough alone
    assert (out[60:80, 70:90] == S.top).all()  # the print inside the top stays
    assert (out[130:145, 60:110] == S.bottom).all() and (out[185:, :] == seg[185:, :]).all()


def test_trousers_the_colour_of_the_skin_keep_their_hands():
    photo, seg = _hands_photo(fabric=SKIN)
    out = relabel_lookalikes(photo, seg)
    assert (out[100:200, 40:120] == S.bottom).mean() > 0.98
