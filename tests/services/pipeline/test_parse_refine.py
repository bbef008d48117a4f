import cv2
import numpy as np

from services.pipeline.parse_refine import _over_classes, refine_labels


def _photo_and_coarse_logits():
    """A 512 x 384 photo, dark left of column 200 and light right of it, and class logits on a
    64 x 48 grid (8-pixel cells) whose edge falls at column 208."""
    photo = np.full((512, 384, 3), 220, np.uint8)
    photo[:, :200] = 40
    logits = np.zeros((64, 48, 2), np.float32)
    logits[:, :26, 0], logits[:, 26:, 1] = 4.0, 4.0
    return photo, logits


def test_the_class_edge_moves_towards_the_photo_edge():
    photo, logits = _photo_and_coarse_logits()
    labels = refine_labels(photo, logits)
    assert labels.shape == photo.shape[:2] and labels.dtype == np.uint8
    coarse = cv2.resize(logits, (384, 512), interpolation=cv2.INTER_LINEAR).argmax(axis=2)
    edge = [int(np.flatnonzero(row)[0]) for row in (labels == 1)[::50]]
    off = abs(int(np.flatnonzero(coarse[0] == 1)[0]) - 200)
    assert off >= 6  # the network's edge is off the photo's
    assert all(abs(e - 200) <= off / 2 for e in edge), (off, edge)  # the refined one is nearer by half


def test_a_shrunk_photo_of_the_refining_size_is_the_guide_and_another_is_ignored():
    photo, logits = _photo_and_coarse_logits()
    expected = refine_labels(photo, logits)
    shrunk = cv2.resize(photo, (192, 256), interpolation=cv2.INTER_AREA)  # REFINE_SIDE 256
    assert np.array_equal(refine_labels(photo, logits, shrunk), expected)
    assert np.array_equal(refine_labels(photo, logits, photo[:100, :100]), expected)


def test_a_larger_shrunk_photo_is_the_guide_s_source():
    photo, logits = _photo_and_coarse_logits()
    larger = cv2.resize(photo, (288, 384), interpolation=cv2.INTER_AREA)
    guide = cv2.resize(larger, (192, 256), interpolation=cv2.INTER_AREA)
    assert np.array_equal(refine_labels(photo, logits, larger), refine_labels(photo, logits, guide))


def test_folding_over_the_classes_is_numpys_reduction():
    a = np.random.default_rng(0).normal(size=(30, 20, 6)).astype(np.float32)
    assert np.array_equal(_over_classes(np.maximum, a), a.max(axis=2))
    assert np.array_equal(_over_classes(np.add, a), a.sum(axis=2))
