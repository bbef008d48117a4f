"""The parse's class edges refined on the photo: the network's class probabilities come at a
quarter of its 192x256 input, so at the photo's size its edges are blocky and fall a few
pixels off the garment's; a guided filter (He et al.) with the photo as the guide moves them
onto the photo's colour edges. Solved with the photo shrunk to ``REFINE_SIDE``.

On 150 real model photos (`make eval-real`'s set, shipped network): top IoU 0.744 -> 0.754,
bottom IoU 0.580 -> 0.591, leak 0.075 -> 0.073 (radius 0.03 of the side tried from 0.01 to
0.06, eps from 0.001 to 0.1).
"""

import cv2
import numpy as np

REFINE_SIDE = 256  # the longer side, in pixels, the probabilities are refined at
RADIUS = 0.03  # the filter's window radius, as a share of that side
EPS = 0.01  # its regularisation, on probabilities and colours in [0, 1]


def refine_labels(image: np.ndarray, logits: np.ndarray, shrunk: np.ndarray | None = None) -> np.ndarray:
    """Class ids ``(h, w) uint8`` for the photo ``image (h, w, 3) uint8`` from class logits
    ``(h', w', c) float32`` over the same extent at any resolution. ``shrunk``: the photo
    already area-resized (the letterbox's), the guide where it has the refining size and the
    guide's source where it is larger (a cheaper resize than the photo's)."""
    h, w = image.shape[:2]
    scale = min(1.0, REFINE_SIDE / max(h, w))
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    if shrunk is None or shrunk.shape[0] < size[1] or shrunk.shape[1] < size[0]:
        shrunk = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    elif shrunk.shape[:2] != size[::-1]:
        shrunk = cv2.resize(shrunk, size, interpolation=cv2.INTER_AREA)
    guide = shrunk.astype(np.float32) / np.float32(255)
    z = cv2.resize(logits, size, interpolation=cv2.INTER_LINEAR)
    z = z.reshape(size[1], size[0], -1)  # resize drops a single channel's axis
    p = np.exp(z - _over_classes(np.maximum, z)[..., None])
    p /= _over_classes(np.add, p)[..., None]
    radius = max(1, round(RADIUS * max(size)))
    q = cv2.ximgproc.guidedFilter(guide, p, radius, EPS).reshape(p.shape)
    labels = q.argmax(axis=2).astype(np.uint8)
    return cv2.resize(labels, (w, h), interpolation=cv2.INTER_NEAREST) if scale < 1 else labels


def _over_classes(ufunc: np.ufunc, a: np.ndarray) -> np.ndarray:
    """``ufunc`` folded over the last axis of ``a (h, w, c)`` one class at a time, ``(h, w)``:
    numpy's reduction over a short last axis is several times slower, and this adds in the
    same order (the same sums)."""
    out = a[..., 0].copy()
    for k in range(1, a.shape[-1]):
        ufunc(out, a[..., k], out=out)
    return out
