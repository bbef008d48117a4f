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
them apart there.

Hands need more: a hand over the trousers, its wrist in a long sleeve, touches no skin the parse
found (the largest share of the texels the bottoms took from skin or background on real photos).
A skin-like region is skin also where it comes within ``APART`` of anything but its own garment
(the sleeve, the backdrop beside the hip), and on a bottom wherever it is ``ALONE`` large, unless
the fabric's own colour is within ``DISTANCE`` of the skin's. A print of the skin's colour inside
a top, away from its edge, stays the top's."""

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
APART = 9  # px at the working size: a skin-like region this near another class than its garment is skin
ALONE = 0.001  # of the working image: a skin-like region of a bottom this large is skin wherever it is


def relabel_lookalikes(photo: np.ndarray, segmentation: np.ndarray) -> np.ndarray:
    """``segmentation (h, w)`` with each target garment's lookalike pixels given the class they
    look like (skin or hair); a new array. The colour models are made once for all targets, and
    the relabelling found at the working size is brought to the photo's in one pass."""
    scene = _Scene(photo, segmentation)
    change: np.ndarray = np.zeros(scene.segmentation.shape, np.uint8)
    for target in TARGETS:
        for cls, mask in scene.lookalikes(scene.segmentation == target).items():
            change[mask] = cls
    out = segmentation.copy()
    if scene.scale >= 1:
        keep = change > 0
    else:
        # a photo pixel takes its working cell's new class where it is of that cell's garment
        size = segmentation.shape[::-1]
        change = cv2.resize(change, size, interpolation=cv2.INTER_NEAREST)
        keep = (change > 0) & (segmentation == cv2.resize(scene.segmentation, size, interpolation=cv2.INTER_NEAREST))
    np.copyto(out, change, where=keep)
    return out


def lookalikes(photo: np.ndarray, segmentation: np.ndarray, garment: np.ndarray) -> dict[int, np.ndarray]:
    """Pixels of ``garment (h, w) bool`` in ``photo (h, w, 3) uint8`` RGB that look like the
    skin or the hair of ``segmentation (h, w)`` more than the fabric and touch it (skin also
    within ``APART`` of another class, or ``ALONE`` large on a bottom), by the class they look
    like: class -> ``(h, w) bool`` (a class without a colour model, or that the garment looks
    like over half of it, is absent)."""
    scene = _Scene(photo, segmentation)
    if scene.scale >= 1:
        return scene.lookalikes(garment)
    h, w = garment.shape
    small = scene.lookalikes(cv2.resize(garment.astype(np.uint8), scene.size, interpolation=cv2.INTER_NEAREST) > 0)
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
    return np.einsum("ni,ni->n", d @ model[1], d)  # three times the three-operand einsum's speed


class _Scene:
    """A photo and its parse at the working size (``WORK_SIDE``), with each class's colour
    model, made once for every garment judged on it."""

    def __init__(self, photo: np.ndarray, segmentation: np.ndarray) -> None:
        h, w = segmentation.shape
        self.scale = WORK_SIDE / max(h, w)
        self.size = (max(1, round(w * self.scale)), max(1, round(h * self.scale)))
        if self.scale < 1:
            photo = cv2.resize(photo, self.size, interpolation=cv2.INTER_LINEAR)
            segmentation = cv2.resize(segmentation, self.size, interpolation=cv2.INTER_NEAREST)
        self.segmentation = segmentation
        self.lab = cv2.cvtColor(photo, cv2.COLOR_RGB2LAB).astype(np.float32)
        self._classes: dict[SegmentationClass, tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]] | None] = {}

    def _class(self, cls: SegmentationClass) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]] | None:
        """The class's pixels ``(h, w) uint8``, each pixel's distance to them and their colour
        model; None with too few pixels for a model."""
        if cls not in self._classes:
            mine = (self.segmentation == cls).astype(np.uint8)
            own = cv2.erode(mine, np.ones((CORE, CORE), np.uint8)) > 0
            self._classes[cls] = (
                None
                if own.sum() < MIN_PIXELS
                else (
                    mine,
                    cv2.distanceTransform(1 - mine, cv2.DIST_L2, 3),
                    _model(self.lab[:, :, MODELS[cls][0]][own]),
                )
            )
        return self._classes[cls]

    def _beside(self, own: int) -> np.ndarray:
        """Pixels within ``APART`` of a class other than ``own`` ``(h, w) bool``."""
        others = (self.segmentation != own).astype(np.uint8)
        return cv2.dilate(others, np.ones((APART, APART), np.uint8)) > 0

    def lookalikes(self, garment: np.ndarray) -> dict[int, np.ndarray]:
        """:func:`lookalikes` of ``garment (h, w) bool`` at the working size."""
        out: dict[int, np.ndarray] = {}
        if garment.sum() < MIN_PIXELS:
            return out
        x, y, w, h = cv2.boundingRect(garment.astype(np.uint8))
        box = np.s_[y : y + h, x : x + w]  # every lookalike region lies in the garment's box
        far = FAR * float(np.hypot(w, h))
        index = np.flatnonzero(garment.ravel())  # the garment's pixels, gathered once for every class
        lab = self.lab.reshape(-1, 3)[index]
        own = int(np.bincount(self.segmentation.ravel()[index]).argmax())
        for cls, (channels, max_share) in MODELS.items():
            found = self._class(cls)
            if found is None:
                continue
            mine, distance, model = found
            pixels = lab[:, channels]
            # The garment's own colours, away from this class: what a leak beside it is not.
            away = distance.ravel()[index] > far
            fabric = pixels[away] if away.sum() >= MIN_PIXELS else pixels
            d2 = _distance2(pixels, model)
            cloth = _model(fabric)
            near = (d2 < DISTANCE**2) & (d2 < _distance2(pixels, cloth))
            if near.sum() > max_share * len(index):
                continue
            like = np.zeros(garment.shape, np.uint8)
            like.ravel()[index] = near
            count, regions, stats, _ = cv2.connectedComponentsWithStats(like[box])
            joined = np.zeros(count, bool)
            touching = (cv2.dilate(mine, np.ones((3, 3), np.uint8)) > 0) & (like > 0)
            joined[regions[touching[box]]] = True
            # where the fabric's own colour is the skin's, the colours say nothing about hands
            if cls == SegmentationClass.skin and _distance2(cloth[0][None], model)[0] >= DISTANCE**2:
                joined[regions[((like > 0) & self._beside(own))[box]]] = True
                if own == SegmentationClass.bottom:
                    joined |= stats[:, cv2.CC_STAT_AREA] >= ALONE * garment.size
            joined[0] = False
            chosen = np.zeros(garment.shape, bool)
            chosen[box] = joined[regions]
            out[int(cls)] = chosen
        return out
