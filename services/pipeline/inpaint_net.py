"""The learned inpainting with the ONNX network, panel by panel.

Each panel's bounding box is prepared as in training (holes and everything outside the panel
filled from the panel's nearest known texel, then the candidate fills, their evidence and
source distances, and the hole mask: ``candidates.network_input``). The network weighs the
candidates per texel; it runs at the working resolution it was trained for (atlases larger
than 512 at half size, and then only the candidates it gives weight to are made at full
size, so a copied pattern keeps its sharpness). Only the hole texels are written back.
Panels run on ``threads`` threads, the network on one thread each.

The network's weights are calibrated before the blend (all chosen on validation atlases,
never on the test split). Trained on 128² crops, the network never sees a whole panel: each
candidate is also tried on a ring of known texels around the panel's holes
(``candidates.ring_scores``) and its weights fall with its error there (``RING_POWER``,
``RING_EPS``): +0.7 to +1.9 dB on the validation atlases. Then the classical ``offset`` fill
counts ``PRIOR`` times more and the weights are sharpened to the power ``SHARPNESS``: the
network is trained to find the nearest candidate texel by texel, but a hole PSNR is lost most
where a wrong copy lands on a smooth panel that the classical fill gets almost exactly right.
"""

from pathlib import Path

import cv2
import numpy as np

from services.pipeline.candidates import candidate_fills, full_size_offsets, network_input, scored_search
from services.pipeline.inpaint import fill_panels
from services.pipeline.offset_fill import shrink
from services.pipeline.onnx_session import cpu_session

WORK_ATLAS = 512  # the atlas resolution the network was trained at
PRIOR = 8.0  # weight of the classical offset fill (candidate 0) relative to the network's
SHARPNESS = 2.0  # power the calibrated weights are raised to
RING_POWER = 4.0  # how strongly a candidate's error on the panel's ring lowers its weight
RING_EPS = 1.0  # squared error (0-255 scale) added to the ring errors: below it, fills are alike
MIN_WEIGHT = 0.02  # calibrated weight under which a candidate is not made at full size


def calibrate(weights: np.ndarray, ring: np.ndarray | None = None) -> np.ndarray:
    """``weights (..., n)`` scaled by how each candidate does on the panel's ring (``ring (n,)``
    mean squared errors of ``candidates.ring_scores``: the best counts 1, the others
    ``((best + RING_EPS) / (own + RING_EPS)) ** RING_POWER``), candidate 0 counted ``PRIOR``
    times, sharpened, summing to 1."""
    out = weights.astype(np.float32).copy()
    if ring is not None:
        out *= (((ring.min() + RING_EPS) / (ring + RING_EPS)) ** RING_POWER).astype(np.float32)
    out[..., 0] *= PRIOR
    out = np.power(out / out.max(axis=-1, keepdims=True), SHARPNESS)
    return out / out.sum(axis=-1, keepdims=True)


class InpaintModel:
    def __init__(self, path: Path | str, threads: int = 1) -> None:
        self.session = cpu_session(path, 1)  # the panels run on the threads instead: faster on 2 cores
        self.threads = threads

    def weights(self, x: np.ndarray) -> np.ndarray:
        """``weights (h, w, n)`` for a network input ``(5n + 1, h, w)``."""
        c, h, w = x.shape
        padded = np.empty((1, c, h + -h % 8, w + -w % 8), np.float32)  # the network halves the size 3 times
        padded[0, :, :h, :w] = x
        padded[0, :, h:, :w] = padded[0, :, h - 1 : h, :w]  # edge padding
        padded[0, :, :, w:] = padded[0, :, :, w - 1 : w]
        out = self.session.run(None, {"input": padded})[0]
        return out[0, :, :h, :w].transpose(1, 2, 0)

    def fill(self, crop: np.ndarray, hole: np.ndarray, known: np.ndarray, factor: int = 1) -> np.ndarray:
        """Fill one nearest-filled crop ``(h, w, 3) uint8``. The network sees it shrunk by
        ``factor``, with the candidates searched and scored there; the candidates it weighs
        are made at full size along the same offsets, refined, but only those it gives at
        least ``MIN_WEIGHT`` somewhere in the hole."""
        h, w = hole.shape
        out = crop.copy()
        small, small_known, small_hole = shrink(crop, known, hole, factor)
        small_known = small_known & ~small_hole
        # the ring at the network's resolution, for the evidence and the ring scores
        search, ring = scored_search(small, small_known, small_hole)
        x = network_input(small, small_hole, small_known, search)
        n = (len(x) - 1) // 5
        if factor == 1:
            weights = calibrate(self.weights(x)[hole], ring)
            fills = x[: 3 * n, hole].T.reshape(-1, n, 3)
        else:
            weights = cv2.resize(self.weights(x), (w, h), interpolation=cv2.INTER_LINEAR).reshape(h, w, n)
            weights = calibrate(weights[hole], ring)
            keep = weights.max(axis=0) >= MIN_WEIGHT
            weights = weights * keep
            weights /= weights.sum(axis=-1, keepdims=True)
            offsets = full_size_offsets(crop, known, search, keep, factor)
            fills = candidate_fills(crop, known, hole, offsets, search.trusted, keep=keep)[0][:, hole].transpose(
                1, 0, 2
            ) / np.float32(255)
        blended = (weights[..., None] * fills).sum(axis=1)  # hole texels only
        out[hole] = np.clip(blended * 255.0 + 0.5, 0, 255).astype(np.uint8)
        return out

    def inpaint(self, atlas: np.ndarray, holes: np.ndarray, panel: np.ndarray) -> np.ndarray:
        """Fill ``holes (s, s) bool`` of ``atlas (s, s, 3) uint8``; other texels unchanged."""
        factor = max(1, atlas.shape[0] // WORK_ATLAS)
        return fill_panels(
            atlas, holes, panel, lambda crop, hole, known: self.fill(crop, hole, known, factor), self.threads
        )
