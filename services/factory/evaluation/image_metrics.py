"""PSNR and SSIM over a mask of pixels, for the texture and inpainting evaluations.

Images are ``(h, w, 3) uint8``; ``mask (h, w) bool`` selects the pixels scored. PSNR is
capped at 60 dB (a flat colour filled exactly would otherwise be infinite and swamp the
averages). SSIM is the usual one (Gaussian window, sigma 1.5, on luma), its map averaged over
the mask. An empty mask gives NaN, not an error: the evaluations average with ``np.nanmean``,
so a garment with nothing to score (no hole texels, say) drops out of that average.
"""

import cv2
import numpy as np

PSNR_CAP = 60.0


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB of ``a`` against ``b`` (``(h, w, 3) uint8``) over
    ``mask (h, w) bool``, every colour of every masked pixel counted alike: ``10 log10(255² /
    MSE)``, at most ``PSNR_CAP``; NaN for an empty mask."""
    if not mask.any():
        return float("nan")
    mse = np.mean((a[mask].astype(np.float64) - b[mask].astype(np.float64)) ** 2)
    return float(min(10 * np.log10(255.0**2 / max(mse, 1e-10)), PSNR_CAP))


def ssim(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """Structural similarity of ``a`` and ``b`` (``(h, w, 3) uint8``) on luma, its map averaged
    over ``mask (h, w) bool``; NaN for an empty mask."""
    if not mask.any():
        return float("nan")
    x = cv2.cvtColor(a, cv2.COLOR_RGB2GRAY).astype(np.float64)
    y = cv2.cvtColor(b, cv2.COLOR_RGB2GRAY).astype(np.float64)
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2

    def blur(z):
        return cv2.GaussianBlur(z, (11, 11), 1.5)

    mx, my = blur(x), blur(y)
    vx, vy, cxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
    s = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
    return float(s[mask].mean())
