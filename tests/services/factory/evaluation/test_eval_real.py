"""eval_real's metrics, FashionAI mapping and bookkeeping, on tiny synthetic arrays and CSVs."""

import numpy as np
import pytest

from api_schemas.garments import CATEGORY_LANDMARKS, Category, GarmentType, SegmentationClass
from services.factory.evaluation.eval_real import (
    FASHIONAI_NAMES,
    LIP_TO_CLASS,
    Outcomes,
    WorstPhotos,
    auto_shares,
    class_leak_counts,
    errors_by_type,
    landmark_errors,
    leak_totals,
    long_sleeves,
    mask_counts,
    mask_scores,
    parse_point,
    plausible_mask,
    read_annotations,
    reference_type,
    sleeve_scores,
    summarize_errors,
    texel_leak_counts,
    type_scores,
)
from services.pipeline.digitize import DigitizeError, DigitizeOptions
from services.pipeline.landmarks import Prediction
from services.pipeline.transfer import transfer
from services.pipeline.views import canonical_views

FASHIONAI_COLUMNS = (
    "neckline_left,neckline_right,center_front,shoulder_left,shoulder_right,armpit_left,armpit_right,"
    "waistline_left,waistline_right,cuff_left_in,cuff_left_out,cuff_right_in,cuff_right_out,top_hem_left,"
    "top_hem_right,waistband_left,waistband_right,hemline_left,hemline_right,crotch,bottom_left_in,"
    "bottom_left_out,bottom_right_in,bottom_right_out"
).split(",")
C = SegmentationClass


def test_parse_point_converts_visibility_to_ours():
    assert parse_point("270_55_1") == (270.0, 55.0, 2)
    assert parse_point("3_4_0") == (3.0, 4.0, 1)
    x, y, v = parse_point("-1_-1_-1")
    assert np.isnan(x) and np.isnan(y) and v == 0


def test_mapping_swaps_every_side_and_skips_the_centres():
    for g, names in FASHIONAI_NAMES.items():
        assert set(CATEGORY_LANDMARKS[g]) - set(names) == {"hem_center" if g == Category.top else "waist_center"}
        assert len(set(names.values())) == len(names) and set(names.values()) <= set(FASHIONAI_COLUMNS)
        for ours, theirs in names.items():
            side = "left" if "left" in ours else "right" if "right" in ours else None
            assert side is None or ("right" if side == "left" else "left") in theirs, (ours, theirs)
    assert FASHIONAI_NAMES[Category.top]["hem_left"] == "top_hem_right"
    assert FASHIONAI_NAMES[Category.bottom]["hem_right_inner"] == "bottom_left_in"


def test_read_annotations_puts_fashionai_points_in_our_order(tmp_path):
    # Column k holds the point (k, 100 + k), visible; waistband_left is absent, crotch occluded.
    cells = [f"{k}_{100 + k}_1" for k in range(len(FASHIONAI_COLUMNS))]
    cells[FASHIONAI_COLUMNS.index("waistband_left")] = "-1_-1_-1"
    cells[FASHIONAI_COLUMNS.index("crotch")] = "7_8_0"
    header = ",".join(["image_id", "image_category", *FASHIONAI_COLUMNS, "category"])
    rows = [f"train/blouse/a.jpg,blouse,{','.join(cells)},blouse", f"train/trousers/b.jpg,trousers,{','.join(cells)},x"]
    (tmp_path / "annotations.csv").write_text("\n".join([header, *rows]) + "\n")
    photos = read_annotations(tmp_path)
    assert [(p.path, p.category) for p in photos] == [
        (tmp_path / "train/blouse/a.jpg", "blouse"),
        (tmp_path / "train/trousers/b.jpg", "trousers"),
    ]
    top, bottom = photos[0].landmarks[Category.top], photos[1].landmarks[Category.bottom]
    assert top.shape == (14, 3) and bottom.shape == (8, 3)
    k = FASHIONAI_COLUMNS.index("neckline_right")
    np.testing.assert_array_equal(top[0], [k, 100 + k, 2])  # neck_left, the wearer's left
    k = FASHIONAI_COLUMNS.index("cuff_left_out")
    np.testing.assert_array_equal(top[CATEGORY_LANDMARKS[Category.top].index("cuff_right_outer")], [k, 100 + k, 2])
    assert top[8, 2] == 0 and np.isnan(top[8, :2]).all()  # hem_center: no FashionAI point
    assert bottom[1, 2] == 0 and bottom[2, 2] == 0  # waist_center (none), waist_right (absent)
    np.testing.assert_array_equal(bottom[3], [7, 8, 1])  # crotch, occluded
    k = FASHIONAI_COLUMNS.index("waistband_right")
    np.testing.assert_array_equal(bottom[0], [k, 100 + k, 2])


def test_landmark_errors_normalize_x_and_y_separately_and_skip_hidden_truth():
    predicted = np.array([[10.0, 20.0, 2, 0.9], [0.0, 0.0, 2, 0.9], [5.0, 5.0, 0, 0.1]])
    truth = np.array([[13.0, 24.0, 2], [1.0, 1.0, 1], [np.nan, np.nan, 0]])
    errors = landmark_errors(predicted, truth, width=100, height=200)
    assert errors[0] == pytest.approx(np.hypot(0.03, 0.02))
    assert np.isnan(errors[1:]).all()


def test_summarize_errors_pools_visible_landmarks():
    errors = np.array([[0.01, np.nan, np.nan], [0.07, 0.03, np.nan]])
    report = summarize_errors(errors, ("a", "b", "c"))
    assert report["ne"] == pytest.approx(0.11 / 3)
    assert report["pck05"] == pytest.approx(2 / 3)
    assert report["count"] == 3
    assert report["ne_per_landmark"] == {"a": pytest.approx(0.04), "b": pytest.approx(0.03), "c": None}
    assert report["median_ne"] == pytest.approx(0.03)
    assert report["gross_share"] == 0.0 and report["ne_within_gross"] == pytest.approx(0.11 / 3)


def test_summarize_errors_keeps_apart_the_points_on_the_wrong_part_of_the_garment():
    report = summarize_errors(np.array([[0.02, 0.04, 0.3, np.nan]]), ("a", "b", "c", "d"))
    assert report["gross_share"] == pytest.approx(1 / 3)
    assert report["ne_within_gross"] == pytest.approx(0.03)
    assert report["median_ne"] == pytest.approx(0.04)
    assert report["ne"] == pytest.approx(0.12)


def test_errors_by_type_split_the_photos_by_their_reference_type():
    errors = np.array([[0.01, np.nan], [0.07, 0.03], [0.2, 0.2]])
    refs = [GarmentType.tshirt, GarmentType.long_sleeve, None]
    report = errors_by_type(errors, refs, ("a", "b"))
    assert set(report) == {"tshirt", "long_sleeve"}  # the photo without a reference is in neither
    assert report["tshirt"] == {"photos": 1, "ne": pytest.approx(0.01), "pck05": 1.0}
    assert report["long_sleeve"] == {"photos": 1, "ne": pytest.approx(0.05), "pck05": 0.5}


def test_mask_scores_exact_values():
    predicted = np.array([[1, 1, 1], [0, 0, 0]], bool)
    reference = np.array([[0, 1, 1], [1, 0, 0]], bool)
    counts = mask_counts(predicted, reference)
    np.testing.assert_array_equal(counts, [2, 3, 3])
    assert mask_scores(counts) == {"iou": 0.5, "precision": pytest.approx(2 / 3), "recall": pytest.approx(2 / 3)}
    assert mask_scores(counts + mask_counts(np.zeros_like(predicted), reference)) == {
        "iou": pytest.approx(2 / 7),
        "precision": pytest.approx(2 / 3),
        "recall": pytest.approx(2 / 6),
    }
    assert mask_scores(np.zeros(3, int)) == {"iou": 0.0, "precision": 0.0, "recall": 0.0}


def test_a_mask_that_misses_the_garment_or_fills_the_frame_is_implausible():
    photo = np.full((40, 30, 3), 250, np.uint8)
    photo[5:35, 5:25] = (200, 30, 60)  # a red garment on white
    right = np.zeros((40, 30), bool)
    right[5:35, 5:25] = True
    assert plausible_mask(photo, right)
    shadows = np.zeros_like(right)
    shadows[25:35, 5:25] = True  # a third of it
    assert not plausible_mask(photo, shadows)
    assert not plausible_mask(photo, np.ones_like(right))
    white = np.full_like(photo, 250)  # white on white: nothing to judge the mask by
    assert plausible_mask(white, shadows)


def test_class_leak_counts_keep_apart_each_garment_and_the_leak_off_its_outline():
    reference = np.full((1, 12), C.background)
    reference[0, :4] = C.top  # the reference's top, then its backdrop
    ours = np.full((1, 12), C.background)
    ours[0, :6] = C.top  # 2 px over the edge: on the outline
    ours[0, 9:] = C.bottom  # 5 px and more from the top: off the edge
    counts = class_leak_counts(ours, reference)
    np.testing.assert_array_equal(counts, [[2, 0, 6], [3, 3, 3]])  # GARMENT_CLASSES: top, bottom
    assert counts[:, 0].sum() == leak_totals(counts)[0]


def test_lip_ids_map_to_our_classes():
    lip = [0, 1, 2, 5, 6, 7, 9, 12, 13, 14, 15, 16, 17, 18]
    expected = ["background", "other", "hair", "top", "other", "other", "bottom", "other"] + ["skin"] * 5
    assert LIP_TO_CLASS[lip].tolist() == [C[c] for c in [*expected, "other"]]


def test_leak_totals_count_garment_pixels_on_skin_hair_and_background():
    ours = np.array([[C.top, C.top, C.bottom, C.other, C.top, C.skin]])
    reference = np.array([[C.top, C.skin, C.background, C.background, C.hair, C.skin]])
    np.testing.assert_array_equal(leak_totals(class_leak_counts(ours, reference)), [3, 4])
    reference = LIP_TO_CLASS[np.array([[5, 7, 13, 0, 12, 2]])]  # a coat or skirt under a garment is no leak
    np.testing.assert_array_equal(leak_totals(class_leak_counts(ours, reference)), [1, 4])


def test_auto_shares_count_photos_by_category():
    t, s, b = GarmentType.tshirt, GarmentType.long_sleeve, GarmentType.shorts
    assert auto_shares([[t], [s, b], [], []]) == {"auto_top": 0.5, "auto_bottom": 0.25, "auto_nothing": 0.5}


class FakeDigitizer:
    def __init__(self, error: Exception | None) -> None:
        self.error = error

    def digitize(self, image, garment, options=None):
        if self.error is not None:
            raise self.error


def test_outcomes_tell_refusals_from_failures():
    image = np.zeros((4, 4, 3), np.uint8)
    nothing = Prediction(landmarks={}, segmentation=np.zeros((4, 4), np.uint8), garments=[])
    found = Prediction(landmarks={}, segmentation=np.zeros((4, 4), np.uint8), garments=[GarmentType.tshirt])
    auto, forced = Outcomes("auto"), Outcomes("tshirt")
    auto.run(FakeDigitizer(None), "a", image, found, None)
    auto.run(FakeDigitizer(DigitizeError("no top or bottom found", code="no-garment")), "b", image, nothing, None)
    auto.run(FakeDigitizer(DigitizeError("a dress", code="unsupported-garment")), "b2", image, nothing, None)
    auto.run(FakeDigitizer(DigitizeError("tshirt: only 3 usable landmarks")), "c", image, found, None)
    forced.run(FakeDigitizer(DigitizeError("tshirt: only 2 usable landmarks")), "d", image, nothing, None)
    forced.run(FakeDigitizer(KeyError("x")), "e", image, found, None)
    assert auto.report() == {
        "digitize_garment": "auto",
        "digitized": 1,
        "refused": 2,
        "unsupported": 1,
        "failures": 1,
        "failed": [{"photo": "c", "error": "DigitizeError: tshirt: only 3 usable landmarks"}],
    }
    assert forced.report()["refused"] == 0 and forced.report()["failed"] == [
        {"photo": "d", "error": "DigitizeError: tshirt: only 2 usable landmarks"},
        {"photo": "e", "error": "KeyError: 'x'"},
    ]


def test_worst_photos_keep_the_lowest_scores_in_order():
    worst = WorstPhotos(count=2, size=16)
    empty = (np.zeros((16, 16), np.uint8), {})
    for score, grey in ((0.5, 50), (0.1, 10), (0.9, 90), (0.3, 30)):
        worst.add(score, "", np.full((16, 16, 3), grey, np.uint8), empty, empty)
    sheet = worst.sheet(columns=3)
    assert sheet.shape == (16, 3 * 40, 3)
    # The reference (right) half of each pair shows the plain photo: 0.1 first, then 0.3, then padding.
    assert [int(sheet[15, x, 0]) for x in (20, 60, 100)] == [10, 30, 255]


def _points(category, **at):
    """Hand-placed points ``(l, 3)`` in our order: the named ones visible, the rest absent."""
    names = CATEGORY_LANDMARKS[category]
    out = np.zeros((len(names), 3))
    out[:, :2] = np.nan
    for name, (x, y) in at.items():
        out[names.index(name)] = (x, y, 2)
    return out


def test_reference_types_come_from_sleeve_and_leg_lengths():
    top = dict(shoulder_left=(60, 20), shoulder_right=(20, 20), hem_left=(60, 100), hem_right=(20, 100))
    arms = dict(armpit_left=(58, 40), armpit_right=(22, 40))
    assert reference_type(Category.top, _points(Category.top, **top, cuff_left_outer=(75, 40))) == "tshirt"
    assert reference_type(Category.top, _points(Category.top, **top, cuff_left_outer=(70, 95))) == "long_sleeve"
    assert reference_type(Category.top, _points(Category.top, **top, cuff_left_outer=(70, 70))) is None  # 3/4
    assert reference_type(Category.top, _points(Category.top, **top, **arms)) == "tank_top"
    assert reference_type(Category.top, _points(Category.top, shoulder_left=(60, 20))) is None
    waist = dict(waist_left=(60, 0), waist_right=(20, 0), crotch=(40, 25))
    assert reference_type(Category.bottom, _points(Category.bottom, **waist, hem_left_outer=(62, 50))) == "shorts"
    assert reference_type(Category.bottom, _points(Category.bottom, **waist, hem_left_outer=(62, 100))) == "trousers"
    assert reference_type(Category.bottom, _points(Category.bottom, crotch=(40, 25))) is None


def test_type_scores_count_only_photos_with_a_reference():
    t, ls, tank = GarmentType.tshirt, GarmentType.long_sleeve, GarmentType.tank_top
    scores = type_scores([(t, t), (t, ls), (None, tank), (ls, ls)])
    assert scores["type_accuracy"] == 2 / 3 and scores["type_reference_photos"] == 3
    assert scores["type_confusion"] == {"long_sleeve": {"long_sleeve": 1}, "tshirt": {"tshirt": 1, "long_sleeve": 1}}
    assert scores["types_chosen"] == {"long_sleeve": 0.5, "tank_top": 0.25, "tshirt": 0.25}
    assert type_scores([(None, t)])["type_accuracy"] is None


def test_long_sleeves_are_read_from_the_arm_skin_over_the_upper_clothes():
    lip = np.zeros((20, 20), np.uint8)
    assert long_sleeves(lip) is None  # no upper clothes
    lip[:10] = 5  # 200 pixels of upper clothes
    assert long_sleeves(lip) is True
    lip[10, :10] = 14  # 10 pixels of arm: 0.05
    assert long_sleeves(lip) is True
    lip[11:13, :] = 15  # 50 pixels of arm: 0.25, between the bounds
    assert long_sleeves(lip) is None
    lip[13, :] = 14  # 70: 0.35
    assert long_sleeves(lip) is False


def test_sleeve_scores_tell_long_sleeves_from_the_rest():
    t, ls, tank = GarmentType.tshirt, GarmentType.long_sleeve, GarmentType.tank_top
    scores = sleeve_scores([(True, ls), (True, t), (False, tank), (False, t)])
    assert scores["sleeve_accuracy"] == 0.75 and scores["sleeve_photos"] == 4
    assert scores["sleeve_confusion"] == {
        "long -> long_sleeve": 1,
        "long -> tshirt": 1,
        "short or none -> tank_top": 1,
        "short or none -> tshirt": 1,
    }
    assert sleeve_scores([])["sleeve_accuracy"] is None


def test_the_card_holds_the_figures_of_every_set(tmp_path):
    from services.factory.evaluation.eval_real import write_card

    scores = {"iou": 0.8, "precision": 0.9, "recall": 0.85}
    leaks = {"leak": 0.05, "leak_off_edge": 0.02}
    shares = {"auto_top": 1.0, "auto_bottom": 0.5, "auto_nothing": 0.0}
    outcome = {"photos": 2, "digitized": 2, "refused": 0, "unsupported": 0, "failures": 0}
    types = {"type_accuracy": 0.75, "type_reference_photos": 4, "types_chosen": {"tshirt": 1.0}}
    report = {
        "model": {
            "top": scores
            | leaks
            | {"sleeve_accuracy": 0.9, "sleeve_photos": 10, "sleeve_confusion": {"long -> tshirt": 1}},
            "all": {"leak": 0.04, "leak_off_edge": 0.01, **shares, **outcome},
        },
        "product": {
            "garment": scores,
            "garment_checked": scores | {"iou": 0.9},
            "all": {"implausible_masks": ["000001"], **shares, **outcome},
        },
        "landmarks": {
            "blouse": {
                "ne": 0.05,
                "pck05": 0.6,
                "count": 10,
                "median_ne": 0.03,
                "gross_share": 0.2,
                "ne_within_gross": 0.035,
                "by_reference_type": {"tshirt": {"photos": 3, "ne": 0.04, "pck05": 0.7}},
                **types,
                **shares,
                **outcome,
            }
        },
    }
    path = tmp_path / "card.md"
    write_card(report, path, tmp_path / "landmarks.onnx")
    text = path.read_text()
    assert "| model | top | 0.800 | 0.900 | 0.850 | 0.050 | 0.020 |" in text
    assert "| product | garment | 0.800 | 0.900 | 0.850 | - | - |" in text
    assert "both garments (the share of all pixels we call garment): 0.040, off the edge 0.010." in text
    assert "0.900 of 10 found tops (long -> tshirt 1)" in text
    assert "| product | garment_checked | 0.900 |" in text and "(1 left out: 000001)" in text
    assert "| blouse | 0.0500 | 0.600 | 10 | 0.750 (4) | tshirt 1.00 |" in text
    assert "| blouse | tshirt | 3 | 0.0400 | 0.700 |" in text
    assert "| blouse | 0.0300 | 0.200 | 0.0350 |" in text
    assert "| landmarks/blouse | 2 | 1.000 | 0.500 | 0.000 | 2 | 0 | 0 | 0 |" in text
    # Written again over a card with hand-written notes: new figures, the notes kept once.
    path.write_text(text.replace("0.800", "0.100") + "\n## What still fails\n\nLong tunics.\n")
    write_card(report | {"model": {"top": scores | {"iou": 0.7}, "all": report["model"]["all"]}}, path, path)
    again = path.read_text()
    assert "| model | top | 0.700 |" in again and "0.100" not in again
    assert again.count("## What still fails\n\nLong tunics.\n") == 1 and again.endswith("Long tunics.\n")


def test_texel_leak_counts_the_texels_whose_pixel_the_reference_calls_no_garment(photos):
    from types import SimpleNamespace

    sample = photos[0]
    options = DigitizeOptions(atlas_size=256)
    garments = {}
    for g, pts in sample["landmarks"].items():
        g = GarmentType(g)
        lm = np.column_stack([pts, np.ones(len(pts))])
        moved = transfer(canonical_views(g, 256), sample["image"], lm, sample["segmentation"], options=options.transfer)
        garments[g] = SimpleNamespace(landmarks=lm, source=moved.source, warp=moved.front)
    result = SimpleNamespace(garments=garments, segmentation=sample["segmentation"])
    leaked, taken = texel_leak_counts(result, sample["segmentation"], options)
    assert taken > 1000 and leaked / taken < 0.02  # the true parsing: texels come from the garment
    skin = np.full_like(sample["segmentation"], C.skin)
    assert tuple(texel_leak_counts(result, skin, options)) == (taken, taken)
