"""Garment pixels that look like the wearer's own skin or hair.

The parse calls part of a neck, a décolleté, an arm or a lock of hair garment where it joins
the garment (real photos: the largest share of the texels taken from skin or hair). The photo
itself says better: the pixels the parse calls skin and hair give a colour model of this
wearer's skin and hair (a Gaussian in CIE Lab; skin in its chroma a*, b* alone, so shading
does not matter), the garment's pixels away from them a model of the fabric, and a garment
pixel within ``DISTANCE`` of the skin's or hair's model and nearer to it than to the fabric's,
in a region that touches the skin or hair, takes that class (:func:`relabel_lookalikes`, which
the landmark model applies to its segmentation): the transfer's sampling mask and the
garment's outline then leave it out, and its texels are inpainted from the panel. A garment
that looks like the skin or the hair over half of it is left alone: the colours cannot tell
them apart there."""

import cv2
import numpy as np

from api_schemas.garments import SegmentationClass

TARGETS = (SegmentationClass.top, SegmentationClass.bottom)  # the garments relabelled
# class -> the Lab channels of its colour model, and the most of the garment's pixels that
# may look like it (more, and the colour does not tell them apart)
MODELS = {SegmentationClass.skin: (slice(1, 3), 0.5), SegmentationClass.hair: (slice(0, 3), 0.5)}
DISTANCE = 3.0  # Mahalanobis distance to the class's colour model
FAR = 0.1  # of the garment's bounding-box diagonal: its pixels this far from the class model the fabric
MIN_PIXELS = 200  # of the class (after the erosion) and of the garment, for a colour model
CORE = 5  # px: the class's pixels are eroded by this square first (its edge mixes colours)
RIDGE = 4.0  # Lab units² added to the covariance's diagonal: a flat skin still has a spread
WORK_SIDE = 384  # px, the longer side it works at: the parse it corrects is coarser still


def relabel_lookalikes(photo: np.ndarray, segmentation: np.ndarray) -> np.ndarray:
    """``segmentation (h, w)`` with each target garment's lookalike pixels given the class they
    look like (skin or hair); a new array."""
    out = segmentation.copy()
    for target in TARGETS:
        for cls, mask in lookalikes(photo, segmentation, segmentation == target).items():
            out[mask] = cls
    return out


def lookalikes(photo: np.ndarray, segmentation: np.ndarray, garment: np.ndarray) -> dict[int, np.ndarray]:
    """Pixels of ``garment (h, w) bool`` in ``photo (h, w, 3) uint8`` RGB that look like the
    skin or the hair of ``segmentation (h, w)`` more than the fabric and touch it, by the class
    they look like: class -> ``(h, w) bool`` (a class without a colour model, or that the
    garment looks like over half of it, is absent)."""
    h, w = garment.shape
    scale = WORK_SIDE / max(h, w)
    if scale >= 1:
        return _lookalike(photo, segmentation, garment)
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    small = _lookalike(
        cv2.resize(photo, size, interpolation=cv2.INTER_LINEAR),
        cv2.resize(segmentation, size, interpolation=cv2.INTER_NEAREST),
        cv2.resize(garment.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0,
    )
    return {
        cls: (cv2.resize(mask.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0) & garment
        for cls, mask in small.items()
    }


def _model(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean ``(c,)`` and inverse covariance ``(c, c)`` of colour ``samples (n, c)``."""
    cov = np.atleast_2d(np.cov(samples.T)) + RIDGE * np.eye(samples.shape[1])
    return samples.mean(axis=0), np.linalg.inv(cov)


def _distance2(colours: np.ndarray, model: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    d = colours - model[0]
    return np.einsum("ni,ij,nj->n", d, model[1], d)


def _lookalike(photo: np.ndarray, segmentation: np.ndarray, garment: np.ndarray) -> dict[int, np.ndarray]:
    out = {}
    lab = cv2.cvtColor(photo, cv2.COLOR_RGB2LAB).astype(np.float32)
    core = np.ones((CORE, CORE), np.uint8)
    _, _, w, h = cv2.boundingRect(garment.astype(np.uint8))
    far = FAR * float(np.hypot(w, h))
    for cls, (channels, max_share) in MODELS.items():
        mine = (segmentation == cls).astype(np.uint8)
        own = cv2.erode(mine, core) > 0
        if own.sum() < MIN_PIXELS or garment.sum() < MIN_PIXELS:
            continue
        colours = lab[..., channels]
        # The garment's own colours, away from this class: what a leak beside it is not.
        away = garment & (cv2.distanceTransform(1 - mine, cv2.DIST_L2, 3) > far)
        fabric = colours[away if away.sum() >= MIN_PIXELS else garment]
        pixels = colours[garment]
        d2 = _distance2(pixels, _model(colours[own]))
        near = (d2 < DISTANCE**2) & (d2 < _distance2(pixels, _model(fabric)))
        if near.sum() > max_share * garment.sum():
            continue
        like = np.zeros(garment.shape, np.uint8)
        like[garment] = near
        count, regions = cv2.connectedComponents(like)
        joined = np.zeros(count, bool)
        joined[regions[(cv2.dilate(mine, np.ones((3, 3), np.uint8)) > 0) & (like > 0)]] = True
        joined[0] = False
        out[int(cls)] = joined[regions]
    return out
