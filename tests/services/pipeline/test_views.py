import numpy as np
import pytest

from api_schemas.garments import GarmentType
from services.pipeline.template import load_template
from services.pipeline.views import build_views, canonical_views


@pytest.mark.parametrize("garment", list(GarmentType))
def test_front_and_back_panels_are_seen_from_their_side(garment):
    template = load_template(garment)
    views = canonical_views(garment, 256)
    for i, panel in enumerate(template.meta["panels"]):
        inside = views.panel == i
        front, back = views.seen["front"][inside].mean(), views.seen["back"][inside].mean()
        if panel["name"].startswith("sleeve"):  # a tube: half of it from each side
            assert 0.3 < front < 0.7 and 0.3 < back < 0.7
        elif panel["facing"] == "front":
            assert front > 0.9 and back < 0.15
        else:
            assert back > 0.8 and front < 0.15


def test_texels_land_inside_the_silhouette_and_landmarks_on_its_edge():
    views = canonical_views(GarmentType.trousers, 256)
    xy = views.texel_xy[~np.isnan(views.texel_xy[..., 0])]
    assert xy.min() >= 0 and (xy[:, 0] < views.shape[1]).all() and (xy[:, 1] < views.shape[0]).all()
    px = xy.astype(int)
    assert views.silhouette[px[:, 1], px[:, 0]].mean() > 0.99
    # Every trousers landmark is on the outline (waist, hems, crotch): the silhouette's
    # edge passes within 5 pixels (2 cm; the legs meet just below the crotch).
    import cv2

    edge = views.silhouette - cv2.erode(views.silhouette, np.ones((3, 3), np.uint8))
    dist = cv2.distanceTransform((1 - edge).astype(np.uint8), cv2.DIST_L2, 3)
    for x, y in views.landmarks:
        assert dist[int(y), int(x)] < 5


def test_views_are_left_right_symmetric():
    template = load_template(GarmentType.tshirt)
    views = build_views(template, 256)
    centre = views.landmarks[:, 0].mean()
    assert abs(views.landmarks[1, 0] - centre) < 1.0  # neck_front on the centre line
    mirrored = views.silhouette[:, ::-1]
    overlap = (mirrored & views.silhouette).sum() / views.silhouette.sum()
    assert overlap > 0.97


@pytest.mark.parametrize("garment", [GarmentType.tshirt, GarmentType.shorts])
def test_metres_and_canonical_pixels_map_back_and_forth(garment):
    views = canonical_views(garment, 256)
    xy = np.array([[0.0, 0.0], [17.5, 40.25], [views.shape[1], views.shape[0]]])
    assert np.allclose(views.canonical_of(views.metres_of(xy)), xy)
    # The landmarks come in mirrored pairs about the avatar's centre line X = 0.
    x = views.metres_of(views.landmarks[np.isfinite(views.landmarks).all(1)])[:, 0]
    assert abs(x.min() + x.max()) < 0.01


def test_every_type_shares_the_avatar_frame():
    # The same body, so a T-shirt's and a long sleeve's shoulders sit at one point in metres.
    a, b = canonical_views(GarmentType.tshirt, 256), canonical_views(GarmentType.long_sleeve, 256)
    assert np.abs(a.metres_of(a.landmarks[:4]) - b.metres_of(b.landmarks[:4])).max() < 0.03


def test_the_mirrored_remap_reflects_every_texel_about_the_centre_line():
    views = canonical_views(GarmentType.tshirt, 256)
    on = ~np.isnan(views.texel_xy[..., 0])
    center = np.nanmean(views.landmarks[:, 0])
    x, mirrored = views.texel_remap[..., 0][on], views.mirrored_remap[..., 0][on]
    assert np.allclose(x + mirrored, 2 * center - 1, atol=1e-3)  # remap coordinates: pixel centres less 0.5
    assert np.array_equal(views.mirrored_remap[..., 1], views.texel_remap[..., 1])
    assert views.mirrored_remap is views.mirrored_remap  # made once per cached view


@pytest.mark.parametrize("garment", list(GarmentType))
def test_texels_face_the_view_across_a_panel_and_turn_away_at_its_sides(garment):
    views = canonical_views(garment, 256)
    facing = views.facing
    assert facing.shape == views.panel.shape and (facing[views.panel < 0] == 0).all()
    on = views.panel >= 0
    assert (facing[on] > 0).all()
    for p in np.unique(views.panel[on]):
        assert 0.8 < np.median(facing[views.panel == p]) < 1.2
    front = views.panel == 0  # a front panel: its middle column faces the view, its sides turn away
    xs = np.nonzero(front)[1]
    middle = front & (np.abs(np.arange(256) - np.median(xs)) < 0.1 * np.ptp(xs))[None, :]
    sides = front & (np.abs(np.arange(256) - np.median(xs)) > 0.4 * np.ptp(xs))[None, :]
    assert facing[middle].mean() > facing[sides].mean()
