"""Texture transfer on real synthetic photos with their ground-truth landmarks."""

import numpy as np
import pytest

from api_schemas.garments import GARMENT_CLASS, GarmentType
from services.factory.evaluation.eval_texture import true_photo_positions
from services.factory.training.dense_targets import FRONT, VALID, dense_targets
from services.pipeline import atlas as codes
from services.pipeline.correspondence import COORD_CENTER, COORD_SCALE, DenseField
from services.pipeline.prints import print_mask
from services.pipeline.transfer import TransferError, TransferOptions, fit_warp, tile, transfer
from services.pipeline.views import canonical_views

SIZE = 256


def truth_landmarks(sample, garment):
    pts = sample["landmarks"][garment.value]
    return np.column_stack([pts, np.ones(len(pts))])


def garments_of(photos):
    return [(i, GarmentType(g)) for i in range(len(photos)) for g in photos[i]["landmarks"]]


def true_field(sample, step: int = 8) -> DenseField:
    """The dense correspondence the generator's UV map gives, on cells every ``step`` pixels."""
    targets = dense_targets(sample)
    h, w = targets.shape[:2]
    ys, xs = np.mgrid[step // 2 : h : step, step // 2 : w : step]
    cell = targets[ys, xs]
    return DenseField(
        metres=np.asarray(COORD_CENTER) + COORD_SCALE * cell[..., :2],
        scale=np.where(cell[..., VALID] > 0, 0.001, 1.0),  # sure to a millimetre: the spline follows it
        front=(cell[..., FRONT] == 1).astype(float),
        photo_xy=np.stack([xs + 0.5, ys + 0.5], -1),
    )


def warp_error(sample, g, dense=None) -> float:
    views = canonical_views(g, SIZE)
    warp = fit_warp(views, truth_landmarks(sample, g), sample["segmentation"], TransferOptions(), dense)
    got, want = warp.at(views.texel_xy), true_photo_positions(sample, g, SIZE)
    both = views.seen["front"] & ~np.isnan(want[..., 0])
    return float(np.linalg.norm(got[both] - want[both], axis=1).mean() / np.hypot(*sample["image"].shape[:2]))


def test_warp_puts_texels_near_where_the_renderer_put_them(photos):
    # A 2D warp of a 3D garment in another pose: about 1% of the diagonal on average.
    assert np.mean([warp_error(photos[i], g) for i, g in garments_of(photos)]) < 0.02


def test_dense_correspondences_bring_the_texels_closer(photos):
    pairs = [
        (warp_error(photos[i], g), warp_error(photos[i], g, true_field(photos[i]))) for i, g in garments_of(photos)
    ]
    without, dense = np.mean(pairs, axis=0)
    assert dense < 0.6 * without


@pytest.mark.parametrize("back", ["plain", "mirror", "copy", "tile", "inpaint"])
def test_sources_and_known_texels(photos, back):
    i, g = garments_of(photos)[0]
    sample = photos[i]
    views = canonical_views(g, SIZE)
    result = transfer(
        views, sample["image"], truth_landmarks(sample, g), sample["segmentation"], options=TransferOptions(back=back)
    )
    assert set(np.unique(result.source)) <= {codes.HOLE, codes.SEEN, codes.COPIED, codes.OUTSIDE}
    assert (result.source[views.panel < 0] == codes.OUTSIDE).all()
    assert (result.source == codes.SEEN).mean() > 0.15
    copied = (result.source == codes.COPIED).mean()
    assert (copied > 0.1) if back != "inpaint" else (copied == 0)
    assert (result.atlas[result.source == codes.HOLE] == 0).all()


def test_seen_texels_are_of_the_garment_not_of_the_background(photos):
    i, g = garments_of(photos)[0]
    sample = photos[i]
    views = canonical_views(g, SIZE)
    result = transfer(views, sample["image"], truth_landmarks(sample, g), sample["segmentation"])
    xy = result.front.at(views.texel_xy)[result.source == codes.SEEN].astype(int)
    assert (sample["segmentation"][xy[:, 1], xy[:, 0]] == (1 if g == GarmentType.tshirt else 2)).all()


def test_a_back_photo_fills_the_back(photos):
    i, g = garments_of(photos)[0]
    sample = photos[i]
    views = canonical_views(g, SIZE)
    lm = truth_landmarks(sample, g)
    # The same photo stands in for the back view: the back panels take it as "seen_back".
    result = transfer(views, sample["image"], lm, sample["segmentation"], sample["image"], lm, sample["segmentation"])
    assert (result.source == codes.SEEN_BACK).mean() > 0.1
    with pytest.raises(TransferError, match="back photo needs"):
        transfer(views, sample["image"], lm, sample["segmentation"], back_photo=sample["image"])
    # A back view without usable landmarks is set aside, with the reason, for the front's strategy.
    blind = lm.copy()
    blind[:, 3] = 0
    result = transfer(
        views, sample["image"], lm, sample["segmentation"], sample["image"], blind, sample["segmentation"]
    )
    assert result.back is None and "back photo not used: only 0 usable landmarks" in result.back_error
    assert (result.source == codes.COPIED).mean() > 0.1


def test_a_back_photo_set_aside_leaves_the_prints_off_the_back_as_without_one(photos):
    i, g = garments_of(photos)[0]
    sample = photos[i]
    views = canonical_views(g, SIZE)
    lm, seg = truth_landmarks(sample, g), sample["segmentation"]
    photo = sample["image"].copy()
    ys, xs = np.nonzero(seg == GARMENT_CLASS[g])
    cy, cx, r = int(np.median(ys)), int(np.median(xs)), max(3, int(0.08 * np.ptp(xs)))
    photo[cy - r : cy + r, cx - r : cx + r] = 255 - np.median(photo[ys, xs], axis=0)  # a logo on the chest
    assert print_mask(photo, seg == GARMENT_CLASS[g]).any()
    blind = lm.copy()
    blind[:, 3] = 0
    set_aside = transfer(views, photo, lm, seg, photo, blind, seg)
    alone = transfer(views, photo, lm, seg)  # plain: the logo's texels left to the inpainting
    assert np.array_equal(set_aside.atlas, alone.atlas) and np.array_equal(set_aside.source, alone.source)


def test_too_few_landmarks_is_a_clear_error(photos):
    i, g = garments_of(photos)[0]
    sample = photos[i]
    views = canonical_views(g, SIZE)
    lm = truth_landmarks(sample, g)
    lm[2:, 3] = 0.0
    with pytest.raises(TransferError, match="only 2 usable landmarks"):
        transfer(views, sample["image"], lm, sample["segmentation"])
    with pytest.raises(TransferError, match="expected landmarks of shape"):
        transfer(views, sample["image"], lm[:3], sample["segmentation"])


def test_tiles_are_seamless_mirrors():
    patch = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)
    out = tile(patch, 20)
    assert out.shape == (20, 20, 3)
    assert np.array_equal(out[:4, :6], patch) and np.array_equal(out[:4, 6:12], patch[:, ::-1])


def test_the_parse_edge_left_out_grows_with_the_garment():
    from services.pipeline.transfer import EDGE, eroded_mask

    for side in (40, 400):
        mask = np.zeros((side + 20, side + 20), bool)
        mask[10 : 10 + side, 10 : 10 + side] = True
        kept = eroded_mask(mask)
        assert kept.dtype == np.uint8 and not kept[~mask].any()
        band = max(1, round(EDGE * np.hypot(side, side)))
        row = kept[10 + side // 2, 10 : 10 + side]
        assert row[:band].sum() == 0 and row[band] == 1 and row[side // 2] == 1
    assert not eroded_mask(np.zeros((8, 8), bool)).any()


def test_texels_turned_away_from_the_view_are_left_to_the_inpainting(photos):
    i, g = garments_of(photos)[0]
    sample = photos[i]
    views = canonical_views(g, SIZE)
    marks = truth_landmarks(sample, g)
    every = transfer(views, sample["image"], marks, sample["segmentation"])
    turned = transfer(views, sample["image"], marks, sample["segmentation"], options=TransferOptions(min_facing=0.4))
    away = views.facing < 0.4
    assert (turned.source[away & (views.panel >= 0)] == codes.HOLE).all()
    assert ((every.source == codes.SEEN) & away).sum() > 100
    kept = ~away
    assert (turned.source[kept] == every.source[kept]).all()
