"""A top's hem that the parse calls the bottom.

On real model photos the parse ends a top at the wearer's waist: the part of an untucked top
that hangs over the trousers or a skirt goes to the bottom (on the real dev photos 6 % of the
pixels called bottom are the top's, the largest share of the bottom's false pixels). The
colours tell them apart where the top and the bottom differ: bottom cells joined to the top
through cells of the top's colour, nearer to the top's fabric than to the bottom's, go to the
top (:func:`reclaim_hem`).

The fabrics are the CIE Lab medians of each garment's cells away from the other (``AWAY``
cells); a cell is the top's where its distance to the top's fabric is at most ``NEARER`` of
its distance to the bottom's and within ``SAME_FABRIC``. Where the two fabrics are closer than
``DISTINCT`` (black on black) nothing changes. Like ``pieces``, it works on the network's parse
grid and raises the logits of the cells it gives the top just above the best other class.
"""

import cv2
import numpy as np

from api_schemas.garments import SegmentationClass
from services.pipeline.pieces import give_cells, grid_lab

AWAY = 8  # cells from the other garment: the fabric's own colour
DISTINCT = 10.0  # CIE Lab units (ΔE*76) between the two fabrics' medians
NEARER = 0.7  # a cell's distance to the top's fabric over its distance to the bottom's
SAME_FABRIC = 30.0  # CIE Lab units from the top's fabric
MIN_CELLS = 12  # of each fabric, for a median


def reclaim_hem(image: np.ndarray, parse: np.ndarray) -> np.ndarray:
    """``parse (c, h, w)`` logits for ``image (H, W, 3) uint8`` RGB (the network's input) with
    the bottom's cells that are the top's hem raised to the top; a new array."""
    labels = parse.argmax(axis=0)
    top, bottom = labels == SegmentationClass.top, labels == SegmentationClass.bottom
    out = parse.copy()
    if top.sum() < MIN_CELLS or bottom.sum() < MIN_CELLS:
        return out
    far_from_top = cv2.distanceTransform((~top).astype(np.uint8), cv2.DIST_L2, 3) > AWAY
    far_from_bottom = cv2.distanceTransform((~bottom).astype(np.uint8), cv2.DIST_L2, 3) > AWAY
    own_top, own_bottom = top & far_from_bottom, bottom & far_from_top
    if own_top.sum() < MIN_CELLS or own_bottom.sum() < MIN_CELLS:
        return out
    lab = grid_lab(image, labels.shape)
    fabric_top, fabric_bottom = np.median(lab[own_top], axis=0), np.median(lab[own_bottom], axis=0)
    if np.linalg.norm(fabric_top - fabric_bottom) < DISTINCT:
        return out
    d_top = np.linalg.norm(lab - fabric_top, axis=-1)
    d_bottom = np.linalg.norm(lab - fabric_bottom, axis=-1)
    like = bottom & (d_top <= NEARER * d_bottom) & (d_top <= SAME_FABRIC)
    n, regions = cv2.connectedComponents(like.astype(np.uint8), connectivity=8)
    joined = np.zeros(n, bool)
    joined[regions[like & (cv2.dilate(top.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)]] = True
    joined[0] = False
    give_cells(out, SegmentationClass.top, joined[regions])
    return out
