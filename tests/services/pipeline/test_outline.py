import numpy as np

from api_schemas.garments import CATEGORY_LANDMARKS, LANDMARK_NAMES, GarmentType
from services.pipeline.outline import CHAINS, outer_contour, outline_correspondences, segments
from services.pipeline.views import canonical_views


def test_contour_orientation_does_not_depend_on_the_shape_drawn():
    mask = np.zeros((50, 60), np.uint8)
    mask[10:40, 5:30] = 1
    a = outer_contour(mask)
    b = outer_contour(mask[:, ::-1])
    area = lambda c: np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])  # noqa: E731
    assert np.sign(area(a)) == np.sign(area(b)) != 0
    assert outer_contour(np.zeros((5, 5), np.uint8)).shape == (0, 2)


def test_chains_name_real_landmarks_and_absent_ones_drop_out():
    for category, chain in CHAINS.items():
        assert set(chain) <= set(CATEGORY_LANDMARKS[category])
    names = LANDMARK_NAMES[GarmentType.tank_top]
    every = segments(GarmentType.tshirt, np.ones(len(names), bool))
    assert (names.index("shoulder_left"), names.index("cuff_left_outer")) in every and len(every) == 12
    no_cuffs = np.array(["cuff" not in n for n in names])
    armhole = (names.index("shoulder_left"), names.index("armpit_left"))
    assert armhole in segments(GarmentType.tank_top, no_cuffs) and len(segments(GarmentType.tank_top, no_cuffs)) == 8
    assert len(segments(GarmentType.shorts, np.ones(8, bool))) == 8  # a closed loop


def test_an_affine_copy_of_the_outline_matches_point_for_point():
    garment = GarmentType.trousers
    views = canonical_views(garment, 256)
    contour = outer_contour(views.silhouette)
    scale, shift = 1.7, np.array([30.0, 12.0])
    # The "photo" is the canonical silhouette scaled up: matched points follow the scaling.
    import cv2

    h, w = views.shape
    photo_mask = cv2.resize(views.silhouette, (int(w * scale), int(h * scale)), interpolation=cv2.INTER_NEAREST)
    photo_mask = np.pad(photo_mask, ((12, 0), (30, 0)))
    photo_contour = outer_contour(photo_mask)
    usable = np.ones(len(views.landmarks), bool)
    canon, photo = outline_correspondences(
        garment, contour, views.landmarks, photo_contour, views.landmarks * scale + shift, usable, per_segment=4
    )
    assert len(canon) >= 4 * 6
    assert np.abs(canon * scale + shift - photo).max() < 6.0


def test_an_occluded_segment_is_skipped():
    garment = GarmentType.trousers
    views = canonical_views(garment, 256)
    contour = outer_contour(views.silhouette)
    usable = np.ones(len(views.landmarks), bool)
    usable[LANDMARK_NAMES[garment].index("crotch")] = False
    canon, _ = outline_correspondences(
        garment, contour, views.landmarks, contour, views.landmarks, usable, per_segment=3
    )
    full, _ = outline_correspondences(
        garment, contour, views.landmarks, contour, views.landmarks, np.ones_like(usable), per_segment=3
    )
    assert len(full) - len(canon) == 2 * 3
