from api_schemas.garments import (
    CATEGORY_CLASS,
    DEFAULT_TYPE,
    GARMENT_CLASS,
    LANDMARK_NAMES,
    SEGMENTATION_CLASSES,
    Category,
    GarmentType,
    SegmentationClass,
    flip_name,
    flip_permutation,
)
from api_schemas.jobs import JobGarment


def test_landmark_counts_match_the_design():
    assert len(LANDMARK_NAMES[GarmentType.tshirt]) == 14
    assert len(LANDMARK_NAMES[GarmentType.trousers]) == 8


def test_flip_is_an_involution_that_swaps_sides():
    for garment in GarmentType:
        perm = flip_permutation(garment)
        assert [perm[p] for p in perm] == list(range(len(perm)))
        for name in LANDMARK_NAMES[garment]:
            assert flip_name(flip_name(name)) == name
            if "left" in name or "right" in name:
                assert flip_name(name) != name


def test_types_belong_to_categories_and_jobs_accept_every_one():
    assert {g.category for g in GarmentType} == set(Category)
    assert all(DEFAULT_TYPE[c].category is c for c in Category)
    assert {g: GARMENT_CLASS[g] for g in GarmentType} == {g: CATEGORY_CLASS[g.category] for g in GarmentType}
    assert [c.value for c in SegmentationClass] == [0, 1, 2, 3, 4, 5]
    assert SEGMENTATION_CLASSES[1:3] == ("top", "bottom")
    assert {g.value for g in JobGarment} == {"auto", *Category, *GarmentType}
    assert flip_permutation(Category.top) == flip_permutation(GarmentType.tank_top)
