import cv2
import numpy as np

from services.pipeline.candidates import (
    candidate_fills,
    candidate_sources,
    fill_candidates,
    ring_scores,
    shift_errors,
    spread,
)
from services.pipeline.offset_fill import diffuse, offset_fill, ring_diffusion, search_offsets
from tests.support.textures import blob_hole, checks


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
    assert np.array_equal(fills[1], diffuse(damaged, hole))
    assert np.array_equal(fills[2], image)  # the copy along the period is exact
    for f in fills:
        assert np.array_equal(f[~hole], damaged[~hole])
    assert evidence[2][hole].max() < 1e-6 < evidence[1][hole].mean()  # and its evidence says so
    depth = cv2.distanceTransform(hole.astype(np.uint8), cv2.DIST_L2, 3)
    assert np.array_equal(distance[1], depth) and distance[1].max() > 20  # the centre is far from any known texel
    assert (distance[2][hole] > 0).all() and (distance[2][~hole] == 0).all()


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
