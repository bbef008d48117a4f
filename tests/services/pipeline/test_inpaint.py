import cv2
import numpy as np
import pytest

from services.pipeline import candidates
from services.pipeline.candidates import candidate_fills
from services.pipeline.inpaint import CLASSICAL, fill_from_nearest, fill_panels, inpaint_classical, ring_factor
from services.pipeline.offset_fill import NS_RADIUS, diffuse
from tests.support.textures import blob_hole, checks


def two_panels(size: int = 160):
    """A red panel on the left, a blue one on the right, a gap between (FSR needs panels
    of some size)."""
    panel = np.full((size, size), -1, np.int16)
    panel[4:156, 4:76], panel[4:156, 84:156] = 0, 1
    atlas = np.zeros((size, size, 3), np.uint8)
    atlas[panel == 0], atlas[panel == 1] = (200, 30, 30), (30, 30, 200)
    holes = np.zeros((size, size), bool)
    holes[40:90, 40:76] = True  # touches the red panel's right border
    atlas[holes] = 0
    return atlas, holes, panel


@pytest.mark.parametrize("method", CLASSICAL)
def test_holes_fill_from_their_own_panel_and_known_texels_stay(method):
    atlas, holes, panel = two_panels()
    out = inpaint_classical(atlas, holes, panel, method)
    assert np.array_equal(out[~holes], atlas[~holes])
    filled = out[holes].astype(int)
    assert (filled[:, 0] > 150).all() and (filled[:, 2] < 80).all()  # red, no blue leaking in


@pytest.mark.parametrize("method", CLASSICAL)
def test_holes_at_the_bottom_right_of_an_odd_sized_panel_fill_cleanly(method):
    """FSR used to write garbage into its partial blocks at the right and bottom edges."""
    panel = np.zeros((171, 133), np.int16)
    atlas = np.full((171, 133, 3), (40, 120, 200), np.uint8)
    holes = np.zeros(panel.shape, bool)
    holes[100:, 90:] = True
    atlas[holes] = 0
    out = inpaint_classical(atlas, holes, panel, method)
    assert np.abs(out[holes].astype(int) - (40, 120, 200)).max() <= 12  # Telea drifts a little


def test_unknown_method_and_empty_panels():
    atlas, holes, panel = two_panels()
    with pytest.raises(ValueError, match="unknown inpainting method 'magic'"):
        inpaint_classical(atlas, holes, panel, "magic")
    all_holes = panel == 0
    out = inpaint_classical(atlas, all_holes, panel)  # nothing known in panel 0: left alone
    assert np.array_equal(out, atlas)


def test_fill_from_nearest():
    image = np.zeros((1, 5, 3), np.uint8)
    image[0, 0], image[0, 4] = 10, 90
    known = np.array([[True, False, False, False, True]])
    out = fill_from_nearest(image, known)
    assert out[0, :, 0].tolist() == [10, 10, 10, 90, 90] or out[0, :, 0].tolist() == [10, 10, 90, 90, 90]


def test_panels_filled_on_threads_give_the_same_atlas():
    atlas, holes, panel = two_panels()
    holes[40:90, 100:130] = True  # a hole in each panel
    atlas[holes] = 0

    def fill(crop, hole, known):
        return cv2.inpaint(crop, hole.astype(np.uint8), NS_RADIUS, cv2.INPAINT_NS)

    one = fill_panels(atlas, holes, panel, fill)
    assert np.array_equal(fill_panels(atlas, holes, panel, fill, threads=2), one)
    assert np.array_equal(one, inpaint_classical(atlas, holes, panel, "ns"))


def one_panel(image: np.ndarray, hole: np.ndarray):
    """``image`` as a single-panel atlas with ``hole`` blacked out."""
    atlas = image.copy()
    atlas[hole] = 0
    return atlas, np.zeros(hole.shape, np.int16)


def test_ring_takes_the_candidate_best_on_the_ring():
    """A repeating texture: the copy along its period, exact; a smooth gradient: Navier-Stokes
    (a copy drifts by the gradient times the offset)."""
    image = checks()
    hole = blob_hole(image.shape[:2], (80, 70), 25)
    atlas, panel = one_panel(image, hole)
    assert np.array_equal(inpaint_classical(atlas, hole, panel, "ring"), image)
    yy, xx = np.mgrid[:150, :170]
    gradient = np.stack([yy + xx // 2, 2 * xx // 3, 60 + yy // 2], axis=-1).astype(np.uint8)
    atlas, panel = one_panel(gradient, hole)
    assert np.array_equal(
        inpaint_classical(atlas, hole, panel, "ring"), fill_panels(atlas, hole, panel, lambda c, h, k: diffuse(c, h))
    )


def test_ring_on_a_large_atlas_scores_at_the_network_resolution_and_makes_one_candidate(monkeypatch):
    image = checks((1024, 1024), period=18)
    hole = blob_hole(image.shape[:2], (500, 520), 90)
    atlas, panel = one_panel(image, hole)
    made = []
    monkeypatch.setattr(
        candidates, "candidate_fills", lambda *a, keep, **k: made.append(keep) or candidate_fills(*a, keep=keep, **k)
    )
    assert ring_factor(1024) == 2 and ring_factor(512) == ring_factor(1000) == 1
    assert np.array_equal(inpaint_classical(atlas, hole, panel, "ring"), image)  # the copy at full size, exact
    assert len(made) == 1 and made[0].sum() == 1


def test_ring_on_threads_gives_the_same_atlas():
    atlas, holes, panel = two_panels()
    holes[40:90, 100:130] = True
    atlas[holes] = 0
    one = inpaint_classical(atlas, holes, panel, "ring")
    assert np.array_equal(inpaint_classical(atlas, holes, panel, "ring", threads=2), one)
