"""Prints on a garment: the pixels of a photo that show a placed print (a logo, a word, a chest
motif) rather than the fabric, so that a back made from the front can leave them out.

A print is told apart by where its colours are, not by what they are: the garment's pixels
are clustered by colour (CIELAB, lightness halved so shading splits fewer clusters), and a
cluster that covers a small share of the garment, stays within a small part of its width and
height and stands out from the fabric around it is a print. All-over patterns (stripes,
checks, florals, a tiled word) spread every colour across the garment and keep them; a colour
block spans the garment's width; a band of shading is close in colour to the fabric beside it.
"""

import cv2
import numpy as np

CLUSTERS = 8
MAX_SHARE = 0.25  # a print covers at most this share of the garment's pixels
MAX_SPREAD = 0.5  # and its 5-95 % extent is at most this share of the garment's, across and down
MIN_SHARE = 0.0005  # smaller clusters are noise and JPEG ringing
MIN_CONTRAST = 15.0  # CIELAB distance (lightness halved) from the fabric around it
SAMPLES = 4000  # pixels the clusters are fitted on
WORK_SIDE = 512  # the longer side, in pixels, prints are searched at


def print_mask(photo: np.ndarray, garment: np.ndarray, seed: int = 0) -> np.ndarray:
    """Which pixels of ``photo (h, w, 3) uint8`` within ``garment (h, w) bool`` show a print,
    ``(h, w) bool``; the letters' and motifs' gaps are closed and a margin of 2 pixels added.
    Photos larger than ``WORK_SIDE`` are searched shrunk to it (a print is tens of pixels)."""
    if photo.shape[:2] != garment.shape:
        raise ValueError(f"garment mask {garment.shape} does not match photo {photo.shape[:2]}")
    h, w = garment.shape
    scale = min(1.0, WORK_SIDE / max(h, w))
    if scale < 1:
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        small = cv2.resize(photo, size, interpolation=cv2.INTER_AREA)
        inside = cv2.resize(garment.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
        found = cv2.resize(_prints(small, inside, seed), (w, h), interpolation=cv2.INTER_NEAREST)
    else:
        found = _prints(photo, garment, seed)
    return (cv2.dilate(found, np.ones((5, 5), np.uint8)) > 0) & garment


def _prints(photo: np.ndarray, garment: np.ndarray, seed: int) -> np.ndarray:
    """The print clusters' pixels, gaps closed, ``(h, w) uint8`` 0/1."""
    ys, xs = np.nonzero(garment)
    out = np.zeros(garment.shape, np.uint8)
    if len(ys) < 50 * CLUSTERS:
        return out
    lab = cv2.cvtColor(photo, cv2.COLOR_RGB2LAB)[ys, xs].astype(np.float32)
    lab[:, 0] *= 0.5
    rng = np.random.default_rng(seed)
    fit = lab[rng.choice(len(lab), min(len(lab), SAMPLES), replace=False)]
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 0.5)
    cv2.setRNGSeed(seed)
    _, _, centers = cv2.kmeans(fit, CLUSTERS, None, criteria, 2, cv2.KMEANS_PP_CENTERS)
    labels = np.argmin(((lab[:, None, :] - centers[None]) ** 2).sum(-1), axis=1)
    extent = np.array([np.ptp(np.percentile(c, [5, 95])) for c in (xs, ys)])
    printed = np.zeros(len(ys), bool)
    ring = np.ones((7, 7), np.uint8)
    for c in range(CLUSTERS):
        sel = labels == c
        share = sel.mean()
        if not MIN_SHARE <= share <= MAX_SHARE:
            continue
        spread = np.array([np.ptp(np.percentile(v[sel], [5, 95])) for v in (xs, ys)])
        if not (spread <= MAX_SPREAD * extent).all():
            continue
        region = np.zeros(garment.shape, np.uint8)
        region[ys[sel], xs[sel]] = 1
        around = (cv2.dilate(region, ring) > 0)[ys, xs] & ~sel  # the garment's pixels just outside it
        if around.any() and np.linalg.norm(centers[c] - np.median(lab[around], axis=0)) >= MIN_CONTRAST:
            printed |= sel
    out[ys[printed], xs[printed]] = 1
    size = max(3, int(0.02 * max(extent)) | 1)  # letters' counters and a motif's thin gaps
    return cv2.morphologyEx(out, cv2.MORPH_CLOSE, np.ones((size, size), np.uint8))
