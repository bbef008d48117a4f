import cv2
import numpy as np
import pytest

from services.pipeline.offset_fill import (
    DEEP_BAND,
    NS_RADIUS,
    best_offset,
    copy_along,
    diffuse,
    match_errors,
    offset_fill,
    refine_offsets,
    search_offsets,
)
from tests.support.textures import blob_hole, checks


def test_match_errors_equal_the_brute_force_sums():
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (40, 30, 3)).astype(np.uint8)
    known = rng.random((40, 30)) > 0.3
    error, pairs, reach = match_errors(image, known, ~known)
    colour = image / 255.0
    for dy, dx in [(3, 4), (-5, 7), (10, -2), (0, -9)]:
        a = (slice(max(0, -dy), 40 - max(0, dy)), slice(max(0, -dx), 30 - max(0, dx)))
        b = (slice(max(0, dy), 40 - max(0, -dy)), slice(max(0, dx), 30 - max(0, -dx)))
        both = known[a] & known[b]
        assert pairs[dy, dx] == pytest.approx(both.sum(), abs=1e-2)
        assert reach[dy, dx] == pytest.approx((~known[a] & known[b]).sum(), abs=1e-2)
        assert error[dy, dx] == pytest.approx(((colour[a] - colour[b]) ** 2)[both].mean(), rel=1e-4)


def test_the_period_of_checks_is_found_and_a_hole_refilled_exactly():
    image = checks()
    hole = blob_hole(image.shape[:2], (80, 70), 25)
    damaged = image.copy()
    damaged[hole] = 0
    (dy, dx), ratio = best_offset(damaged, ~hole, hole)
    assert ratio < 1e-3
    h, w = hole.shape  # the pattern maps onto itself under the offset
    assert np.array_equal(
        image[max(0, -dy) : h - max(0, dy), max(0, -dx) : w - max(0, dx)],
        image[max(0, dy) : h - max(0, -dy), max(0, dx) : w - max(0, -dx)],
    ), (dy, dx)
    out = offset_fill(damaged, ~hole, hole)
    assert np.array_equal(out, image)
    diffused = cv2.inpaint(damaged, hole.astype(np.uint8), NS_RADIUS, cv2.INPAINT_NS)
    assert np.abs(diffused[hole].astype(int) - image[hole]).mean() > 30  # diffusion blurs the checks away


def test_a_large_crop_is_searched_shrunk_and_still_copied_exactly():
    image = checks((700, 640), period=18)
    hole = blob_hole(image.shape[:2], (300, 350), 60)
    damaged = image.copy()
    damaged[hole] = 0
    assert np.array_equal(offset_fill(damaged, ~hole, hole), image)


def test_a_texture_that_does_not_repeat_is_left_to_navier_stokes():
    rng = np.random.default_rng(1)
    image = cv2.GaussianBlur(rng.integers(0, 256, (120, 120, 3)).astype(np.uint8), (0, 0), 3)
    hole = blob_hole(image.shape[:2], (60, 60), 18)
    damaged = image.copy()
    damaged[hole] = 0
    assert np.array_equal(offset_fill(damaged, ~hole, hole), diffuse(damaged, hole))


def test_diffuse_is_navier_stokes_near_the_border_and_close_to_it_deep_in_a_hole():
    yy, xx = np.mgrid[:200, :220]
    image = np.stack([yy, xx, (yy + xx) // 2], axis=-1).astype(np.uint8)  # smooth: diffusion's case
    small = blob_hole(image.shape[:2], (100, 110), DEEP_BAND // 2)  # no texel deeper than the band
    assert np.array_equal(diffuse(image, small), cv2.inpaint(image, small.astype(np.uint8), NS_RADIUS, cv2.INPAINT_NS))
    hole = blob_hole(image.shape[:2], (100, 110), 40)
    damaged = image.copy()
    damaged[hole] = 0  # the small image must not see these zeros as colours
    out = diffuse(damaged, hole)
    assert np.array_equal(out[~hole], image[~hole])
    whole = cv2.inpaint(damaged, hole.astype(np.uint8), NS_RADIUS, cv2.INPAINT_NS)
    assert np.abs(out[hole].astype(int) - whole[hole]).mean() < 4

    def error(a):
        return np.abs(a[hole].astype(int) - image[hole]).mean()

    assert error(out) < error(whole) + 0.5


def test_only_the_known_texels_are_copied_from():
    """The placeholder colours around a panel (outside ``known``) never reach the hole."""
    image = checks()
    known = np.zeros(image.shape[:2], bool)
    known[:, :100] = True
    hole = blob_hole(image.shape[:2], (60, 75), 15) & known
    known &= ~hole
    damaged = image.copy()
    damaged[~known] = (0, 255, 0)
    out = offset_fill(damaged, known, hole)
    assert not (out[hole] == (0, 255, 0)).all(axis=1).any()
    assert np.array_equal(out[~hole], damaged[~hole])


def test_copy_along_takes_the_nearest_repeat_and_reports_what_it_cannot_reach():
    image = np.zeros((1, 12, 3), np.uint8)
    image[0, :, 0] = np.arange(12) * 10
    hole = np.zeros((1, 12), bool)
    hole[0, [0, 5, 6]] = True
    known = ~hole
    known[0, 3] = False  # 0 can reach only 3 (unknown) and 6 (a hole), then 9
    out, left, steps = copy_along(image, known, hole, (0, 3))
    assert out[0, [0, 5, 6], 0].tolist() == [90, 80, 90]  # 5 <- 8 (+3) before 2 (-3); 6 <- 9
    assert steps[0, [0, 5, 6]].tolist() == [3, 1, 1] and steps[~hole].max() == 0
    assert not left.any()
    out, left, _ = copy_along(image, known, hole, (0, 20))
    assert left[0, [0, 5, 6]].all()


def test_searched_offsets_start_with_the_best_and_hold_one_of_each_opposite_pair():
    image = checks()
    hole = blob_hole(image.shape[:2], (80, 70), 25)
    offsets, trusted, _ = search_offsets(image, ~hole, hole, 5)
    assert len(offsets) == 5 and trusted
    assert offsets[0] == best_offset(image, ~hole, hole)[0]
    assert len(set(offsets) | {(-a, -b) for a, b in offsets}) == 10


def test_refine_offsets_moves_each_rough_offset_to_the_nearby_period():
    image = checks((300, 320), period=18)
    known = np.ones(image.shape[:2], bool)
    known[100:160, 120:200] = False
    assert refine_offsets(image, known, [(0, 16), (17, 1), (0, 18)], 2) == [(0, 18), (18, 0), (0, 18)]
    # where shifts match equally (a plain colour), the given offset stays
    assert refine_offsets(np.full((80, 80, 3), 90, np.uint8), known[:80, :80], [(3, 5)], 1) == [(3, 5)]


def test_copy_along_matches_a_walk_texel_by_texel():
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (37, 53, 3)).astype(np.uint8)
    known = rng.random((37, 53)) > 0.6
    hole = ~known & (rng.random((37, 53)) > 0.3)
    for offset in [(0, 5), (3, -4), (-7, 2), (11, 0)]:
        out, left, steps = copy_along(image, known, hole, offset)
        for y, x in zip(*np.nonzero(hole), strict=True):
            walk = [
                (k, s)
                for k in range(1, 60)
                for s in (k, -k)
                if 0 <= y + s * offset[0] < 37
                and 0 <= x + s * offset[1] < 53
                and known[y + s * offset[0], x + s * offset[1]]
            ]
            if not walk:
                assert left[y, x] and steps[y, x] == 0
                continue
            k, s = walk[0]
            assert not left[y, x] and steps[y, x] == k
            assert np.array_equal(out[y, x], image[y + s * offset[0], x + s * offset[1]])
        assert np.array_equal(out[~hole], image[~hole])
