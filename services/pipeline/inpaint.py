"""Filling the atlas holes: classical methods (OpenCV's Telea, Navier-Stokes and FSR, the
copy from the texture's repeats of ``offset_fill``, and ``ring``: of the network's candidate
fills, the one that does best on a ring of known texels, ``candidates.ring_fill``; the learned
network is in ``inpaint_net``). Each panel is filled on its own, from its own texels only, so
colours never leak across the gaps between panels; known texels are never altered.
"""

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Literal

import cv2
import numpy as np

from services.pipeline.atlas import put
from services.pipeline.candidates import ring_fill
from services.pipeline.offset_fill import offset_fill

ClassicalMethod = Literal["telea", "ns", "fsr", "offset", "ring"]
CLASSICAL: tuple[str, ...] = ("telea", "ns", "fsr", "offset", "ring")


def panel_boxes(panel: np.ndarray) -> list[tuple[int, slice, slice]]:
    """``(panel id, rows, cols)`` of each panel's bounding box, with a 2-texel border."""
    out = []
    for p in np.flatnonzero(np.bincount(panel[panel >= 0].ravel())):
        x, y, w, h = cv2.boundingRect((panel == p).astype(np.uint8))  # a tenth of np.nonzero's time
        out.append(
            (
                int(p),
                slice(max(y - 2, 0), min(y + h + 2, panel.shape[0])),
                slice(max(x - 2, 0), min(x + w + 2, panel.shape[1])),
            )
        )
    return out


def fill_from_nearest(image: np.ndarray, known: np.ndarray) -> np.ndarray:
    """``image`` with every unknown pixel set to its nearest known pixel's value."""
    if known.all() or not known.any():
        return image.copy()
    _, labels = cv2.distanceTransformWithLabels(
        (~known).astype(np.uint8), cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL
    )
    flat = np.flatnonzero(known.ravel())
    lut = np.zeros(labels.max() + 1, np.int64)
    lut[labels.ravel()[flat]] = flat
    return image.reshape(-1, image.shape[-1])[lut[labels]].reshape(image.shape)


def _fsr(image: np.ndarray, known: np.ndarray, block: int = 16) -> np.ndarray:
    """``cv2.xphoto`` FSR on ``image`` where ``known (h, w) uint8`` is 0. FSR writes garbage in
    the partial blocks at the right and bottom edges, so the image gets a replicated border
    of a block, grown to whole blocks, and loses it again."""
    h, w = known.shape
    pad = (block, block - h % block + block, block, block - w % block + block)
    padded = cv2.copyMakeBorder(image, *pad, cv2.BORDER_REPLICATE)
    out = np.zeros_like(padded)
    cv2.xphoto.inpaint(padded, cv2.copyMakeBorder(known, *pad, cv2.BORDER_REPLICATE), out, cv2.xphoto.INPAINT_FSR_FAST)
    return out[block : block + h, block : block + w]


def ring_factor(size: int) -> int:
    """How many times smaller than an atlas of side ``size`` the ``ring`` candidates are
    searched and scored: at the network's working resolution, as the network does."""
    from services.pipeline.inpaint_net import WORK_ATLAS  # not at the top: inpaint_net imports this module

    return max(1, size // WORK_ATLAS)


def _classical(
    crop: np.ndarray, hole: np.ndarray, known: np.ndarray, method: str, radius: int, factor: int
) -> np.ndarray:
    if method == "offset":
        return offset_fill(crop, known, hole)
    if method == "ring":
        return ring_fill(crop, known, hole, factor)
    if method == "telea":
        return cv2.inpaint(crop, hole.astype(np.uint8), radius, cv2.INPAINT_TELEA)
    if method == "ns":
        return cv2.inpaint(crop, hole.astype(np.uint8), radius, cv2.INPAINT_NS)
    if method == "fsr":
        # FSR takes seconds on large holes: solve at quarter resolution (but small panels), then
        # keep its low frequencies only where the full-resolution texels are missing.
        h, w = hole.shape
        factor = max(1, min(4, min(h, w) // 40))  # FSR fails on images under about 32 pixels
        small = cv2.resize(crop, (w // factor, h // factor), interpolation=cv2.INTER_AREA)
        small_known = cv2.resize((~hole).astype(np.uint8), small.shape[1::-1], interpolation=cv2.INTER_NEAREST)
        if factor > 1:
            small_known = cv2.erode(small_known, np.ones((2, 2), np.uint8))
        return cv2.resize(_fsr(small, small_known), (w, h), interpolation=cv2.INTER_LINEAR)
    raise ValueError(f"unknown inpainting method {method!r}; choose from {CLASSICAL}")


def fill_panels(
    atlas: np.ndarray,
    holes: np.ndarray,
    panel: np.ndarray,
    fill: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    threads: int = 1,
) -> np.ndarray:
    """Fill ``holes`` of ``atlas`` panel by panel with ``fill(crop, hole, known) -> filled crop``.

    Each panel's bounding box is handed over with the texels of other panels, the gaps and
    the holes set to the panel's nearest known colours, so a fill sees only its own panel
    (``known``: the panel's texels outside the holes, the ones to copy from), and panels can
    be filled in any order: on ``threads`` threads at once (OpenCV and ONNX Runtime release
    the GIL). A panel with no known texel is left as it is; only hole texels are written back.
    """
    jobs = []
    for p, rows, cols in panel_boxes(panel):
        inside = panel[rows, cols] == p
        hole = holes[rows, cols] & inside
        known = inside & ~hole
        if hole.any() and known.any():
            jobs.append((rows, cols, hole, known))

    def run(job: tuple[slice, slice, np.ndarray, np.ndarray]) -> np.ndarray:
        rows, cols, hole, known = job
        return fill(fill_from_nearest(atlas[rows, cols], known), hole, known)

    out = atlas.copy()
    if threads > 1 and len(jobs) > 1:
        with ThreadPoolExecutor(min(threads, len(jobs))) as pool:
            filled = list(pool.map(run, jobs))
    else:
        filled = [run(job) for job in jobs]
    for (rows, cols, hole, _), crop in zip(jobs, filled, strict=True):
        put(out[rows, cols], np.ascontiguousarray(crop), hole)
    return out


def inpaint_classical(
    atlas: np.ndarray,
    holes: np.ndarray,
    panel: np.ndarray,
    method: ClassicalMethod = "telea",
    radius: int = 3,
    threads: int = 1,
) -> np.ndarray:
    """Fill ``holes (s, s) bool`` of ``atlas (s, s, 3) uint8`` panel by panel, on ``threads``
    threads (:func:`fill_panels`).

    ``panel (s, s) int16`` is the texel's panel (-1 between panels). A panel with no known
    texel at all is left as it is. Texels outside ``holes`` are returned unchanged.
    """
    if method not in CLASSICAL:
        raise ValueError(f"unknown inpainting method {method!r}; choose from {CLASSICAL}")
    factor = ring_factor(atlas.shape[0]) if method == "ring" else 1
    return fill_panels(
        atlas, holes, panel, lambda crop, hole, known: _classical(crop, hole, known, method, radius, factor), threads
    )
