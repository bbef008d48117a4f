"""One garment, one class: patches of ``other`` inside a target garment that are its own fabric.

On real photos the parse calls parts of plain tops ``other`` (a blob in the middle of the
torso, where the generator's dresses have their bodices: the largest share of the top's
missed pixels), and the texture transfer then leaves them out. A patch of ``other`` is given
to the target garment it touches when

- its colour is the garment's (CIE Lab median within ``SAME_FABRIC`` of the garment's pixels
  around it): a jacket, a skirt or a bag of another colour stays ``other``;
- it lies within the garment's rows (``INSIDE`` of it between the garment's top and bottom
  rows): a skirt or a dress's skirt below a top of its colour stays ``other``;
- it is smaller than the garment: where most of it is ``other`` (a dress the parse calls a
  top in places) the parse is left alone.

It works on the network's parse grid (the photo area-averaged to it), where a patch is a few
cells: the logits of the cells given away are raised just above ``other``'s, so the labels,
the refined segmentation and ``auto``'s areas all follow.
"""

import cv2
import numpy as np

from api_schemas.garments import SegmentationClass

TARGETS = (SegmentationClass.top, SegmentationClass.bottom)
SAME_FABRIC = 12.0  # CIE Lab units (ΔE*76) between the medians of a patch and its garment
INSIDE = 0.8  # share of a patch's cells within the garment's rows
RING = 3  # cells: the garment's own cells this near a patch give its colour there
MARGIN = 0.1  # logit above the best other class for a cell given to the garment


def grid_lab(image: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    """``image (H, W, 3) uint8`` RGB area-averaged to the grid ``hw`` as CIE Lab ``(h, w, 3)
    float32`` (L in 0..100, a and b centred on 0)."""
    h, w = hw
    lab = cv2.cvtColor(cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA), cv2.COLOR_RGB2LAB).astype(np.float32)
    lab[..., 0] *= 100 / 255  # OpenCV's 8-bit Lab: L in 0..255, a and b offset by 128
    lab[..., 1:] -= 128
    return lab


def give_cells(parse: np.ndarray, cls: int, cells: np.ndarray) -> None:
    """Raise the logits of class ``cls`` in ``parse (c, h, w)`` at ``cells (h, w) bool`` just
    above the best other class (``MARGIN``), in place: the labels, the refined segmentation and
    ``auto``'s areas all follow."""
    best = np.delete(parse, cls, axis=0).max(axis=0)
    parse[cls][cells] = best[cells] + MARGIN


def merge_pieces(image: np.ndarray, parse: np.ndarray) -> np.ndarray:
    """``parse (c, h, w)`` logits of the network for ``image (H, W, 3) uint8`` RGB (its input,
    any size: it is averaged to the parse's grid) with same-fabric patches of ``other``
    inside a target garment raised to that garment; a new array, the input is not changed."""
    lab = grid_lab(image, parse.shape[1:])
    labels = parse.argmax(axis=0)
    out = parse.copy()
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * RING + 1, 2 * RING + 1))
    n, patches = cv2.connectedComponents((labels == SegmentationClass.other).astype(np.uint8), connectivity=8)
    for target in TARGETS:
        garment = labels == target
        if not garment.any():
            continue
        rows = np.flatnonzero(garment.any(axis=1))
        top_row, bottom_row = rows[0], rows[-1]
        taken = np.zeros(labels.shape, bool)
        for k in range(1, n):
            patch = patches == k
            size = int(patch.sum())
            if size >= garment.sum():
                continue
            inside = patch[top_row : bottom_row + 1].sum() / size
            around = cv2.dilate(patch.astype(np.uint8), kernel).astype(bool) & garment
            if inside < INSIDE or not around.any():
                continue
            if np.linalg.norm(np.median(lab[patch], axis=0) - np.median(lab[around], axis=0)) > SAME_FABRIC:
                continue
            taken |= patch
        give_cells(out, target, taken)
    return out
