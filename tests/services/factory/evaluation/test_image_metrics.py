import math

import numpy as np
import pytest

from services.factory.evaluation.image_metrics import PSNR_CAP, psnr, ssim


def noisy_pair(k: int, shape=(64, 80)) -> tuple[np.ndarray, np.ndarray]:
    """A random image ``(h, w, 3) uint8`` kept ``k`` away from 0 and 255, and the same with
    every colour moved by ``+k`` or ``-k`` at random: a squared error of exactly ``k²``."""
    rng = np.random.default_rng(k)
    a = rng.integers(k, 256 - k, (*shape, 3)).astype(np.uint8)
    sign = rng.choice([-1, 1], a.shape)
    return a, (a.astype(int) + k * sign).astype(np.uint8)


def test_identical_images_score_the_cap_and_ssim_one():
    a, _ = noisy_pair(3)
    mask = np.ones(a.shape[:2], bool)
    assert psnr(a, a, mask) == PSNR_CAP
    assert ssim(a, a, mask) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("k", [1, 5, 20])
def test_psnr_of_plus_minus_k_offsets_is_the_formula(k):
    a, b = noisy_pair(k)
    mask = np.ones(a.shape[:2], bool)
    assert psnr(a, b, mask) == pytest.approx(20 * math.log10(255 / k), abs=1e-9)
    assert psnr(b, a, mask) == psnr(a, b, mask)


def test_only_the_masked_pixels_count():
    a, b = noisy_pair(5)
    mask = np.zeros(a.shape[:2], bool)
    mask[:, :40] = True
    b[:, 40:] = 255 - a[:, 40:]  # far off, but outside the mask
    assert psnr(a, b, mask) == pytest.approx(20 * math.log10(255 / 5), abs=1e-9)
    c = a.copy()
    c[:, 60:] = 0  # more than the SSIM window's 5 pixels from the mask
    assert ssim(a, c, mask) == pytest.approx(1.0, abs=1e-12)
    assert ssim(a, c, np.ones(a.shape[:2], bool)) < 0.9


def test_psnr_is_capped_where_the_error_is_tiny():
    a = np.full((300, 300, 3), 128, np.uint8)
    b = a.copy()
    b[0, 0, 0] = 129  # 10 log10(255² · 270000) = 112.5 dB uncapped
    assert psnr(a, b, np.ones(a.shape[:2], bool)) == PSNR_CAP


def test_ssim_of_two_flat_images_is_the_luminance_term():
    """Flat images have no variance: SSIM is ``(2 x y + c1) / (x² + y² + c1)`` of their grey levels."""
    x, y, c1 = 100.0, 140.0, (0.01 * 255) ** 2
    a, b = np.full((40, 40, 3), x, np.uint8), np.full((40, 40, 3), y, np.uint8)
    expected = (2 * x * y + c1) / (x * x + y * y + c1)
    assert ssim(a, b, np.ones((40, 40), bool)) == pytest.approx(expected, rel=1e-9)


def test_noise_lowers_ssim_the_more_the_stronger():
    mask = np.ones((64, 80), bool)
    scores = [ssim(*noisy_pair(k), mask) for k in (1, 5, 20)]
    assert 1 > scores[0] > scores[1] > scores[2] > 0


def test_an_empty_mask_gives_nan():
    a, b = noisy_pair(5)
    empty = np.zeros(a.shape[:2], bool)
    assert math.isnan(psnr(a, b, empty)) and math.isnan(ssim(a, b, empty))
