import numpy as np
import pytest

from services.factory.synth.generator import Config, Generator


def test_a_sample_does_not_depend_on_the_samples_before_it():
    config = Config(width=128, height=160)
    warm = Generator(config)
    for i in range(2):
        warm.sample(5, i)
    a = warm.sample(5, 2)
    b = Generator(config).sample(5, 2)
    assert np.array_equal(a.image, b.image)
    assert np.array_equal(a.uv, b.uv)
    assert a.record == b.record


def test_outfit_styles_label_what_is_worn():
    """Every supported garment worn is a target; skirts, dresses and jackets are class other,
    and a dress leaves no target at all."""
    from api_schemas.garments import Category, GarmentType, SegmentationClass

    config = Config(
        width=96,
        height=128,
        tops=("tshirt", "long_sleeve", "tank_top"),
        bottoms=("trousers", "shorts"),
        outfits=("separates", "skirt", "dress", "jacket"),
    )
    generator = Generator(config)
    seen = {}
    for i in range(60):
        sample = generator.sample(9, i)
        seen.setdefault(sample.record["outfit"], sample)
        if len(seen) == 4:
            break
    assert set(seen) == {"separates", "skirt", "dress", "jacket"}
    categories = {k: {GarmentType(g).category for g in s.record["garments"]} for k, s in seen.items()}
    assert categories == {
        "separates": {Category.top, Category.bottom},
        "jacket": {Category.top, Category.bottom},
        "skirt": {Category.top},
        "dress": set(),
    }
    assert set(seen["skirt"].record["other"]) == {"skirt"} and "jacket" in seen["jacket"].record["other"]
    dress = seen["dress"].segmentation
    assert not np.isin(dress, [SegmentationClass.top, SegmentationClass.bottom]).any()
    assert (dress == SegmentationClass.other).mean() > 0.05
    assert (seen["skirt"].segmentation == SegmentationClass.bottom).sum() == 0


@pytest.mark.parametrize("category", ["top", "bottom"])
def test_product_garments_hang_on_a_hanger_that_is_background(category):
    """A top from a hook out of its collar, a bottom from a trouser hanger clipped to its waist."""
    from api_schemas.garments import GARMENT_CLASS, GarmentType, SegmentationClass

    config = Config(width=96, height=128, mode="product", garment=category, tops=("long_sleeve",), bottoms=("shorts",))
    generator = Generator(config)
    samples = [generator.sample(3, i) for i in range(24)]
    assert {"product", "product_flat", "product_hanger"} <= {s.record["mode"] for s in samples}
    label = GARMENT_CLASS[GarmentType.long_sleeve if category == "top" else GarmentType.shorts]
    seen = []
    for hung in (s for s in samples if s.record["mode"] == "product_hanger"):
        top = np.argwhere(hung.segmentation == label)[:, 0].min()
        above = hung.image[: max(top - 1, 1)].astype(int)
        backdrop = np.median(hung.image[:2].reshape(-1, 3), axis=0)
        seen.append((np.abs(above - backdrop).sum(axis=2) > 60).sum())
        assert (hung.segmentation[: max(top - 1, 1)] == SegmentationClass.background).all()
    # something (the hook) differs from the backdrop above the garment, yet nothing there is labelled
    assert max(seen) > 3


def test_some_product_shots_are_a_skirt_alone_labelled_other():
    from api_schemas.garments import SegmentationClass

    config = Config(width=96, height=128, mode="product", outfits=("separates", "skirt"))
    generator = Generator(config)
    alone = [s for s in (generator.sample(3, i) for i in range(30)) if not s.record["garments"]]
    assert alone and all(set(s.record["other"]) == {"skirt"} for s in alone)
    for s in alone:
        assert (s.segmentation == SegmentationClass.other).mean() > 0.05
        assert not np.isin(
            s.segmentation, [SegmentationClass.top, SegmentationClass.bottom, SegmentationClass.skin]
        ).any()
    without = Config(width=96, height=128, mode="product", outfits=("separates",))
    assert all(Generator(without).sample(3, i).record["garments"] for i in range(10))


def test_flat_long_sleeves_lie_spread_out_or_down_along_the_body():
    from api_schemas.garments import LANDMARK_NAMES, GarmentType

    config = Config(width=96, height=128, mode="product", garment="top", tops=("long_sleeve",))
    generator = Generator(config)
    names = LANDMARK_NAMES[GarmentType.long_sleeve]
    drop = {}  # cuffs below the armpits, in photo heights
    for i in range(40):
        record = generator.sample(5, i).record
        garment = record["garments"]["long_sleeve"]
        assert ("sleeves" in garment) == (record["mode"] == "product_flat")
        if "sleeves" in garment:
            lm = np.asarray(garment["landmarks"])
            cuffs = lm[[names.index("cuff_left_outer"), names.index("cuff_right_outer")], 1].mean()
            armpits = lm[[names.index("armpit_left"), names.index("armpit_right")], 1].mean()
            drop.setdefault(garment["sleeves"], []).append((cuffs - armpits) / config.height)
    assert set(drop) == {"spread", "laid"}
    assert min(drop["laid"]) > max(drop["spread"])


def test_tops_are_cut_with_the_neckline_their_record_names():
    from api_schemas.garments import GarmentType
    from services.factory.synth import necklines

    config = Config(width=96, height=128, tops=("tshirt", "tank_top"), bottoms=("shorts",))
    generator = Generator(config)
    shapes = set()
    for i in range(12):
        record = generator.sample(3, i).record
        for name, garment in record["garments"].items():
            if GarmentType(name).category.value == "top":
                neckline = garment["neckline"]
                assert neckline["shape"] in necklines.NECKLINES or (name, neckline["shape"]) == ("tank_top", "camisole")
                shapes.add(neckline["shape"])
            else:
                assert "neckline" not in garment
    assert len(shapes) >= 2


def test_loose_tops_widen_at_the_cuffs_and_hem_and_not_at_the_shoulders():
    from api_schemas.garments import LANDMARK_NAMES, GarmentType

    generator = Generator(Config(width=96, height=128, tops=("long_sleeve", "tank_top")))
    g = GarmentType.long_sleeve
    t = generator.templates[g]
    lm, names = t.landmark_vertices, LANDMARK_NAMES[g]
    rest = t.vertices.astype(np.float64)
    drawn = []
    for seed in range(20):
        moved, ease = generator._loosen(g, rest, np.random.default_rng(seed))
        shift = np.linalg.norm(moved - rest, axis=1)
        drawn.append(ease)
        assert shift[lm[names.index("shoulder_left")]] < 1e-9
        assert shift[lm[names.index("neck_front")]] < 1e-9
        assert abs(shift[lm[names.index("cuff_left_outer")]] - ease["sleeves"]) < 1e-4
        assert abs(shift[lm[names.index("hem_center")]] - ease["body"]) < 1e-4
    assert any(e["sleeves"] > 0 for e in drawn) and any(e["sleeves"] == 0 for e in drawn)
    assert any(e["body"] > 0 for e in drawn) and any(e["body"] == 0 for e in drawn)
    tank = GarmentType.tank_top
    assert all(
        generator._loosen(tank, generator.templates[tank].vertices.astype(np.float64), np.random.default_rng(s))[1][
            "sleeves"
        ]
        == 0
        for s in range(10)
    )


def test_a_dress_is_one_piece_of_one_fabric():
    """However short the top its bodice is cut from, the bodice goes on under its skirt's top,
    and diagonal stripes run on from the bodice's front into the skirt across the waist."""
    from api_schemas.garments import Category, GarmentType
    from services.factory.synth.textures import TextureSpec

    generator = Generator(Config(width=96, height=128, tops=("tank_top",), outfits=("dress",)))
    body_rest, bone_rest, drapes = generator._blend({"default": 1.0})
    outfit = {Category.top: GarmentType.tank_top}
    stripes = TextureSpec(
        "stripes", 5, {"colors": [[230, 20, 20], [20, 20, 230]], "angle": 45.0, "width": 0.04, "duty": 0.5}
    )
    for seed in range(3):
        pieces = dict(generator._others("dress", outfit, body_rest, bone_rest, drapes, np.random.default_rng(seed)))
        bodice, skirt = pieces["dress"], pieces["skirt"]
        top_y = skirt.vertices[:, 1].max()
        assert bodice.vertices[np.unique(bodice.faces), 1].min() < top_y - 0.02

        tex = generator._dress_textures(GarmentType.tank_top, pieces, stripes)

        def colour(t, uv):
            rows = np.clip((uv[:, 1] * t.shape[0]).astype(int), 0, t.shape[0] - 1)
            return t[rows, np.clip((uv[:, 0] * t.shape[1]).astype(int), 0, t.shape[1] - 1)]

        kept = np.unique(bodice.faces)
        v = bodice.vertices[kept]
        front = (v[:, 2] > np.median(v[:, 2])) & (np.abs(v[:, 0]) < 0.1) & (np.abs(v[:, 1] - top_y + 0.01) < 0.01)
        center = skirt.vertices[skirt.uv[:, 1] == 0][:, [0, 2]].mean(axis=0)
        angle = np.arctan2(v[front, 0] - center[0], v[front, 2] - center[1])
        on_skirt = np.column_stack([(angle + np.pi) / (2 * np.pi), top_y - v[front, 1]])  # the skirt's uv there
        red_bodice = colour(tex["dress"], bodice.uv[kept][front])[:, 0] > 128
        red_skirt = colour(tex["skirt"], on_skirt)[:, 0] > 128
        assert front.sum() >= 10 and (red_bodice == red_skirt).mean() > 0.8


def test_long_sleeves_reach_past_the_cuff_and_only_they():
    """The cuff ring moves ``reach`` metres along the forearm, whole; the shoulder and the sleeve's
    upper part stay; t-shirts and tank tops never reach."""
    from api_schemas.garments import LANDMARK_NAMES, GarmentType

    generator = Generator(Config(width=96, height=128, tops=("tshirt", "long_sleeve", "tank_top")))
    g = GarmentType.long_sleeve
    t = generator.templates[g]
    lm, names = t.landmark_vertices, LANDMARK_NAMES[g]
    rest = t.vertices.astype(np.float64)
    moved = generator._reach_past_cuffs(g, rest, 0.1)
    shift = np.linalg.norm(moved - rest, axis=1)
    for side in ("left", "right"):
        assert shift[lm[names.index(f"shoulder_{side}")]] < 1e-9
        assert shift[lm[names.index(f"armpit_{side}")]] < 1e-9
        outer, inner = lm[names.index(f"cuff_{side}_outer")], lm[names.index(f"cuff_{side}_inner")]
        assert shift[outer] == pytest.approx(0.1, abs=1e-6) and shift[inner] == pytest.approx(0.1, abs=1e-6)
        assert np.allclose(moved[outer] - moved[inner], rest[outer] - rest[inner])
    assert np.array_equal(generator._reach_past_cuffs(g, rest, 0.0), rest)
    reaches = [generator.sleeve_reach(g, np.random.default_rng(s)) for s in range(40)]
    assert any(r == 0 for r in reaches) and all(r == 0 or 0.03 <= r <= 0.13 for r in reaches)
    assert any(r > 0 for r in reaches)
    for other in (GarmentType.tshirt, GarmentType.tank_top):
        assert all(generator.sleeve_reach(other, np.random.default_rng(s)) == 0 for s in range(20))


def test_half_the_long_tops_flare_at_the_hem():
    from api_schemas.garments import GarmentType
    from services.factory.synth.generator import LONG_FLARE, LOOSE_BODY

    generator = Generator(Config(width=96, height=128, tops=("tank_top",)))
    g = GarmentType.tank_top
    rest = generator.templates[g].vertices.astype(np.float64)
    long = [generator._loosen(g, rest, np.random.default_rng(s), long=True)[1]["body"] for s in range(60)]
    flared = [e for e in long if e >= LONG_FLARE[1][0]]
    assert 0.3 < len(flared) / len(long) < 0.8 and max(long) <= LONG_FLARE[1][1]
    regular = [generator._loosen(g, rest, np.random.default_rng(s))[1]["body"] for s in range(60)]
    assert max(regular) <= LOOSE_BODY[1][1] <= LONG_FLARE[1][0]
