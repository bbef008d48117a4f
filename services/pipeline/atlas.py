"""Atlas texel bookkeeping: where each texel's colour came from, and bleeding past panels.

An atlas is ``(s, s, 3) uint8`` RGB in the UV convention of the design (origin top-left,
v down). Texels between panels are never seen by a renderer directly, but mip-mapping and
bilinear filtering mix them into border texels, so they get the colour of the nearest
panel texel.
"""

import cv2
import numpy as np

# Per-texel source codes (the ``source`` mask of a digitization).
HOLE, SEEN, SEEN_BACK, COPIED, INPAINTED, OUTSIDE = 0, 1, 2, 3, 4, 255
SOURCE_NAMES = {
    HOLE: "hole",
    SEEN: "seen",
    SEEN_BACK: "seen_back",
    COPIED: "copied",
    INPAINTED: "inpainted",
    OUTSIDE: "outside",
}


def bleed_index(panel: np.ndarray) -> np.ndarray:
    """For every atlas texel, the column and row of the nearest panel texel ``(s, s, 2) int16``
    (a ``cv2.remap`` map: a gather through it is a tenth of numpy's fancy index)."""
    inside = (panel >= 0).astype(np.uint8)
    _, labels = cv2.distanceTransformWithLabels(1 - inside, cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL)
    flat = np.flatnonzero(inside.ravel())
    lut = np.zeros(labels.max() + 1, np.int64)
    lut[labels.ravel()[flat]] = flat
    nearest = lut[labels]
    w = panel.shape[1]
    return np.stack([nearest % w, nearest // w], axis=-1).astype(np.int16)


def bleed(atlas: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``atlas`` with every texel replaced by its nearest panel texel (panel texels keep
    their own colour); ``index`` from :func:`bleed_index`."""
    return cv2.remap(atlas, index, None, cv2.INTER_NEAREST)


def put(dst: np.ndarray, src: np.ndarray, where: np.ndarray) -> None:
    """``dst[where] = src[where]`` in place for images ``(h, w[, c])`` of one dtype and
    ``where (h, w) bool``: OpenCV's masked copy, a hundredth of a boolean index's time."""
    if dst.shape != src.shape or dst.dtype != src.dtype or where.shape != dst.shape[:2]:
        raise ValueError(f"put: {dst.shape} {dst.dtype} <- {src.shape} {src.dtype} where {where.shape}")
    out = cv2.copyTo(src, where.view(np.uint8), dst)
    if out is not dst and not np.may_share_memory(out, dst):  # OpenCV copied instead of writing in place
        dst[...] = out
