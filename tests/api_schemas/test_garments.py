from api_schemas.garments import LANDMARK_NAMES, GarmentType, flip_name, flip_permutation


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
