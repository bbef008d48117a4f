import cv2
import numpy as np
import pytest

from services.pipeline.tps import ThinPlateSpline


def smooth_warp(p: np.ndarray) -> np.ndarray:
    """A pose-like warp: affine plus a slow bend of 30 px."""
    return p * [1.1, 0.95] + [20, -10] + 30 * np.sin(p[:, ::-1] / 300.0 * np.pi)


def controls(seed: int, n: int = 14) -> np.ndarray:
    return np.random.default_rng(seed).uniform(50, 974, (n, 2))


def test_exact_at_control_points():
    src = controls(0)
    tps = ThinPlateSpline(src, smooth_warp(src))
    assert np.abs(tps(src) - smooth_warp(src)).max() < 1e-6


def test_regularization_trades_exactness_for_smoothness():
    src = controls(1)
    dst = smooth_warp(src) + np.random.default_rng(1).normal(0, 5, src.shape)
    exact, smooth = ThinPlateSpline(src, dst), ThinPlateSpline(src, dst, regularization=1e5)
    assert np.abs(smooth(src) - dst).max() > 0.5
    assert np.abs(smooth.weights).sum() < np.abs(exact.weights).sum()


@pytest.mark.parametrize("seed", range(4))
def test_dense_map_is_within_a_quarter_pixel_of_the_exact_spline(seed):
    src = controls(seed)
    tps = ThinPlateSpline(src, smooth_warp(src))
    map_x, map_y = tps.dense_map((1024, 1024))
    yy, xx = np.mgrid[0:1024, 0:1024] + 0.5
    exact = tps(np.stack([xx, yy], -1))
    assert np.hypot(map_x - exact[..., 0], map_y - exact[..., 1]).max() < 0.25


def test_dense_map_of_an_affine_warp_is_exact_on_odd_shapes():
    src = controls(5)
    tps = ThinPlateSpline(src, src * 1.3 + [5, -7])
    map_x, map_y = tps.dense_map((301, 517))
    yy, xx = np.mgrid[0:301, 0:517] + 0.5
    assert map_x.shape == (301, 517)
    assert np.abs(map_x - (xx * 1.3 + 5)).max() < 1e-3 and np.abs(map_y - (yy * 1.3 - 7)).max() < 1e-3


def test_agrees_with_opencv_thin_plate_spline():
    src = controls(6).astype(np.float32)
    dst = smooth_warp(src).astype(np.float32)
    cv_tps = cv2.createThinPlateSplineShapeTransformer(0)
    cv_tps.estimateTransformation(src[None], dst[None], [cv2.DMatch(i, i, 0) for i in range(len(src))])
    query = np.random.default_rng(7).uniform(0, 1024, (200, 2)).astype(np.float32)
    _, theirs = cv_tps.applyTransformation(query[None])
    assert np.abs(ThinPlateSpline(src, dst)(query) - theirs[0]).max() < 0.01


def test_collinear_controls_still_give_a_warp():
    src = np.column_stack([np.linspace(0, 100, 5), np.zeros(5)])
    out = ThinPlateSpline(src, src + 3)(np.array([[50.0, 0.0]]))
    assert np.allclose(out, [[53.0, 3.0]], atol=1e-6)


@pytest.mark.parametrize(
    "source, target, reg, message",
    [
        (np.zeros((2, 2)), np.zeros((2, 2)), 0.0, "at least 3 control points, got 2"),
        (np.zeros((4, 3)), np.zeros((4, 3)), 0.0, r"source \(4, 3\) and target \(4, 3\) must both be \(n, 2\)"),
        (np.zeros((4, 2)), np.zeros((5, 2)), 0.0, r"source \(4, 2\) and target \(5, 2\)"),
        (np.eye(3, 2), np.eye(3, 2), -1.0, "regularization must be >= 0, got -1.0"),
    ],
)
def test_bad_controls_raise_with_the_bad_value(source, target, reg, message):
    with pytest.raises(ValueError, match=message):
        ThinPlateSpline(source, target, regularization=reg)
