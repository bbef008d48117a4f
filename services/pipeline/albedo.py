"""Albedo: the photo's smooth shading taken out of the transferred texels, so the atlas holds
the fabric's base colour and the 3D viewer does not shade folds and light falloff twice.

A Retinex split of the log-luminance, per panel, at a working resolution of ``WORK`` texels:
steps larger than ``EDGE`` between neighbouring texels are the fabric's (print and stripe
edges, colour blocks), smaller ones are shading; the kept steps are integrated again (a
Poisson solve with a DCT) and what was dropped is the shading. Only its smooth part
(Gaussian, ``SMOOTH`` texels) is divided out, so the knit's fine texture stays, and each panel
keeps the brightness of its well-lit texels (the ``LEVEL`` percentile). Colour ratios are
kept: the light is taken as white.

Optional (``TransferOptions.albedo``, ``--albedo``): on synthetic photos it gains about 2 dB
against the true texture, but on real catalog photos it washes white knits out and lifts
black garments towards grey, so the service keeps the photo's shading until it does not.
"""

import cv2
import numpy as np
from scipy.fft import dctn, idctn

from services.pipeline.inpaint import fill_from_nearest

WORK = 512
EDGE = 0.3  # log-luminance step per texel (at WORK) that is the fabric's, not the light's
SMOOTH = 3.0  # texels at WORK: the shading divided out is this smooth
LEVEL = 90  # percentile of a panel's luminance that stays as it is
LUMA = np.array([0.2126, 0.7152, 0.0722])


def _poisson(gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """The field ``(h, w)`` whose forward differences best match ``gx``, ``gy`` (Neumann
    borders; the last column of ``gx`` and row of ``gy`` are ignored), mean zero."""
    h, w = gx.shape
    div = np.zeros((h, w))
    div[:, 0] = gx[:, 0]
    div[:, 1:-1] = gx[:, 1:-1] - gx[:, :-2]
    div[:, -1] = -gx[:, -2]
    div[0, :] += gy[0, :]
    div[1:-1, :] += gy[1:-1, :] - gy[:-2, :]
    div[-1, :] += -gy[-2, :]
    yy, xx = np.mgrid[:h, :w]
    denom = 2 * np.cos(np.pi * xx / w) + 2 * np.cos(np.pi * yy / h) - 4
    denom[0, 0] = 1.0
    field = dctn(div, type=2, norm="ortho") / denom
    field[0, 0] = 0.0
    return idctn(field, type=2, norm="ortho")


def shading_ratio(atlas: np.ndarray, known: np.ndarray, panel: np.ndarray) -> np.ndarray:
    """What each texel's linear colour is multiplied by to remove the shading, ``(s, s) float``
    (1 off the known texels); ``atlas (s, s, 3) uint8``, ``known (s, s) bool``, ``panel (s, s)``."""
    size = atlas.shape[0]
    known = known & (panel >= 0)
    if not known.any():
        return np.ones(panel.shape)
    filled = fill_from_nearest(atlas, known)  # holes take their neighbours: no false steps at them
    small = cv2.resize(filled, (WORK, WORK), interpolation=cv2.INTER_AREA) if size != WORK else filled
    small_panel = cv2.resize(panel, (WORK, WORK), interpolation=cv2.INTER_NEAREST) if size != WORK else panel
    small_known = cv2.resize(known.astype(np.uint8), (WORK, WORK), interpolation=cv2.INTER_NEAREST) > 0
    lum = ((small.astype(np.float64) / 255.0) ** 2.2) @ LUMA
    log = np.log(np.maximum(lum, 1e-3))
    inside = small_panel >= 0
    gx, gy = np.zeros_like(log), np.zeros_like(log)
    dx, dy = np.diff(log, axis=1), np.diff(log, axis=0)
    link_x = inside[:, 1:] & (small_panel[:, 1:] == small_panel[:, :-1])
    link_y = inside[1:, :] & (small_panel[1:, :] == small_panel[:-1, :])
    gx[:, :-1] = np.where(link_x & (np.abs(dx) > EDGE), dx, 0.0)
    gy[:-1, :] = np.where(link_y & (np.abs(dy) > EDGE), dy, 0.0)
    shade = log - _poisson(gx, gy)
    shade = cv2.GaussianBlur(shade, (0, 0), SMOOTH)
    ratio = np.ones_like(log)
    for p in np.unique(small_panel[inside]):
        sel = (small_panel == p) & small_known
        if sel.sum() < 20:
            continue
        level = np.percentile(log[sel], LEVEL) - np.percentile((log - shade)[sel], LEVEL)
        mine = small_panel == p
        ratio[mine] = np.exp(level - shade[mine])
    if size != WORK:
        ratio = cv2.resize(ratio, (size, size), interpolation=cv2.INTER_LINEAR)
    return np.where(known, ratio, 1.0)


def remove_shading(atlas: np.ndarray, known: np.ndarray, panel: np.ndarray) -> np.ndarray:
    """``atlas (s, s, 3) uint8`` with the smooth shading divided out of its ``known`` texels;
    the others unchanged."""
    ratio = shading_ratio(atlas, known, panel)
    linear = (atlas.astype(np.float64) / 255.0) ** 2.2 * ratio[..., None]
    out = np.round(np.clip(linear, 0.0, 1.0) ** (1 / 2.2) * 255).astype(np.uint8)
    return np.where(known[..., None], out, atlas)
