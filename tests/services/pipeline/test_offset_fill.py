import cv2
import numpy as np
import pytest

from services.pipeline.offset_fill import (
    best_offset,
    candidate_fills,
    candidate_sources,
    copy_along,
    fill_candidates,
    match_errors,
    offset_fill,
    refine_offsets,
    ring_diffusion,
    ring_scores,
    search_offsets,
    shift_errors,
    spread,
)


def checks(shape=(150, 170), period=14, seed=0) -> np.ndarray:
    """A two-colour check pattern with a little periodic texture inside each square."""
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    on = ((yy // (period // 2)) + (xx // (period // 2))) % 2 == 1
    image = np.where(on[..., None], (200, 40, 40), (30, 60, 170)).astype(np.int16)
    image += (((yy % period) * 3 + (xx % period)) % 7)[..., None]  # repeats with the squares
    return image.astype(np.uint8)


def blob_hole(shape, center, radius) -> np.ndarray:
    hole = np.zeros(shape, np.uint8)
    cv2.circle(hole, center, radius, 1, -1)
    return hole.astype(bool)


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
    assert np.array_equal(image[max(0, -dy) : h - max(0, dy), max(0, -dx) : w - max(0, dx)],
                          image[max(0, dy) : h - max(0, -dy), max(0, dx) : w - max(0, -dx)]), (dy, dx)
    out = offset_fill(damaged, ~hole, hole)
    assert np.array_equal(out, image)
    diffused = cv2.inpaint(damaged, hole.astype(np.uint8), 3, cv2.INPAINT_NS)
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
    expected = cv2.inpaint(damaged, hole.astype(np.uint8), 3, cv2.INPAINT_NS)
    assert np.array_equal(offset_fill(damaged, ~hole, hole), expected)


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


def test_shift_errors_are_zero_where_the_texture_repeats_under_the_offset():
    image = checks(period=14)
    known = np.ones(image.shape[:2], bool)
    known[:, 120:] = False  # no partner texel: undefined, not zero
    right, defined = shift_errors(image, known, (0, 14))
    wrong, _ = shift_errors(image, known, (0, 7))
    assert defined[:, :120].all() and not defined[:, 120:].any()
    assert right[defined].max() == 0
    assert wrong[defined].mean() > 0.3


def test_spread_takes_the_nearest_evidence_and_keeps_a_constant():
    values = np.zeros((60, 200), np.float32)
    mask = np.zeros((60, 200), bool)
    mask[:, :20], mask[:, 180:] = True, True
    values[:, :20], values[:, 180:] = 0.1, 0.5
    out = spread(values, mask)
    assert out.shape == values.shape and np.isfinite(out).all()
    assert np.allclose(out[:, :15], 0.1, atol=1e-5) and np.allclose(out[:, 185:], 0.5, atol=1e-5)
    assert out[:, 40].mean() < out[:, 160].mean()  # each side nearer its own evidence
    assert np.allclose(spread(np.full((30, 30), 0.2, np.float32), np.ones((30, 30), bool)), 0.2)


def test_fill_candidates_are_offset_diffusion_then_copies_with_their_evidence():
    image = checks()
    hole = blob_hole(image.shape[:2], (80, 70), 25)
    damaged = image.copy()
    damaged[hole] = 0
    fills, evidence, distance = fill_candidates(damaged, ~hole, hole, copies=3)
    assert fills.shape == (5, *image.shape) and fills.dtype == np.uint8
    assert evidence.shape == distance.shape == (5, *hole.shape) and evidence.dtype == np.float32
    assert np.array_equal(fills[0], offset_fill(damaged, ~hole, hole))
    assert np.array_equal(fills[1], cv2.inpaint(damaged, hole.astype(np.uint8), 3, cv2.INPAINT_NS))
    assert np.array_equal(fills[2], image)  # the copy along the period is exact
    for f in fills:
        assert np.array_equal(f[~hole], damaged[~hole])
    assert evidence[2][hole].max() < 1e-6 < evidence[1][hole].mean()  # and its evidence says so
    depth = cv2.distanceTransform(hole.astype(np.uint8), cv2.DIST_L2, 3)
    assert np.array_equal(distance[1], depth) and distance[1].max() > 20  # the centre is far from any known texel
    assert (distance[2][hole] > 0).all() and (distance[2][~hole] == 0).all()


def test_refine_offsets_moves_each_rough_offset_to_the_nearby_period():
    image = checks((300, 320), period=18)
    known = np.ones(image.shape[:2], bool)
    known[100:160, 120:200] = False
    assert refine_offsets(image, known, [(0, 16), (17, 1), (0, 18)], 2) == [(0, 18), (18, 0), (0, 18)]
    # where shifts match equally (a plain colour), the given offset stays
    assert refine_offsets(np.full((80, 80, 3), 90, np.uint8), known[:80, :80], [(3, 5)], 1) == [(3, 5)]


def test_candidate_sources_follow_trust_and_repeat_the_last_offset():
    assert candidate_sources([(0, 7), (7, 0)], True, 3) == [(0, 7), None, (0, 7), (7, 0), (7, 0)]
    assert candidate_sources([(0, 7)], False, 2) == [None, None, (0, 7), (0, 7)]
    assert candidate_sources([], False, 2) == [None] * 4


def test_candidate_fills_make_only_the_kept_fills_and_the_same_ones():
    image = checks()
    hole = blob_hole(image.shape[:2], (80, 70), 25)
    damaged = image.copy()
    damaged[hole] = 0
    offsets, trusted, _ = search_offsets(damaged, ~hole, hole, 3)
    fills, distance = candidate_fills(damaged, ~hole, hole, offsets, trusted, 3)
    keep = np.array([True, False, False, True, False])
    some, some_distance = candidate_fills(damaged, ~hole, hole, offsets, trusted, 3, keep=keep)
    assert np.array_equal(some[keep], fills[keep]) and np.array_equal(some_distance[keep], distance[keep])
    assert not some[~keep].any() and not some_distance[~keep].any()


def test_copy_along_matches_a_walk_texel_by_texel():
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (37, 53, 3)).astype(np.uint8)
    known = rng.random((37, 53)) > 0.6
    hole = ~known & (rng.random((37, 53)) > 0.3)
    for offset in [(0, 5), (3, -4), (-7, 2), (11, 0)]:
        out, left, steps = copy_along(image, known, hole, offset)
        for y, x in zip(*np.nonzero(hole)):
            walk = [(k, s) for k in range(1, 60) for s in (k, -k)
                    if 0 <= y + s * offset[0] < 37 and 0 <= x + s * offset[1] < 53
                    and known[y + s * offset[0], x + s * offset[1]]]
            if not walk:
                assert left[y, x] and steps[y, x] == 0
                continue
            k, s = walk[0]
            assert not left[y, x] and steps[y, x] == k
            assert np.array_equal(out[y, x], image[y + s * offset[0], x + s * offset[1]])
        assert np.array_equal(out[~hole], image[~hole])


def test_ring_scores_rank_the_copy_along_the_period_first():
    image = checks()
    hole = blob_hole(image.shape[:2], (80, 70), 25)
    damaged = image.copy()
    damaged[hole] = 0
    search = search_offsets(damaged, ~hole, hole, 3)
    if search.ring is None:
        search = search._replace(ring=ring_diffusion(damaged, ~hole, hole))
    scores = ring_scores(damaged, ~hole, search, 3)
    assert scores.shape == (5,) and search.trusted
    assert scores[0] == scores[2] == 0  # the offset fill and the first copy repeat the checks exactly
    assert scores[1] > 100  # Navier-Stokes blurs them
