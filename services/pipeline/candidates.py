"""The inpainting network's candidates: complete classical fills of a crop's hole, the
evidence of how well each would do near each texel, and the network's input built from them.

The candidates are :func:`offset_fill.offset_fill`'s fill, Navier-Stokes, and the copies along
the other offsets of :func:`offset_fill.search_offsets`; the network (``inpaint_net``) weighs
them texel by texel; :func:`ring_fill` takes, without a network, the one that does best on a
ring of known texels around the holes. Offsets are ``(dy, dx)`` in texels, as in ``offset_fill``.
"""

import cv2
import numpy as np

from services.pipeline.atlas import put
from services.pipeline.offset_fill import (
    Search,
    colour_sum,
    copy_along,
    diffuse,
    diffuse_rest,
    refine_offsets,
    ring_diffusion,
    search_offsets,
    shrink,
)

COPIES = 4  # copies along different offsets among the candidates
DISTANCE_SCALE = 64.0  # texels: the candidates' source distances are given to the network over this


def _distance(depth: np.ndarray, left: np.ndarray, steps: np.ndarray, offset: tuple[int, int]) -> np.ndarray:
    """How far each hole texel's colour comes from in texels: ``steps`` times the offset's
    length where copied, the ``depth`` into the hole where diffused."""
    return np.where(left, depth, steps * float(np.hypot(*offset))).astype(np.float32)


def spread(values: np.ndarray, mask: np.ndarray, sigma: float = 3.0) -> np.ndarray:
    """``values (h, w)`` known where ``mask``, averaged around every texel with a Gaussian of
    ``sigma`` (normalised convolution), then 4 and 16 times wider where nothing is that near:
    the nearest evidence, everywhere ``(h, w) float32``. The wide blurs run shrunk (a wide
    Gaussian is smooth, and at full size it costs milliseconds a panel)."""
    h, w = values.shape
    out = np.full(values.shape, np.nan, np.float32)
    weight = mask.astype(np.float32)
    weighted = values.astype(np.float32) * weight
    for scale in (1, 4, 16):
        size = (max(1, w // scale), max(1, h // scale))
        num, den = (
            cv2.GaussianBlur(cv2.resize(a, size, interpolation=cv2.INTER_AREA), (0, 0), sigma)
            for a in (weighted, weight)
        )
        if scale > 1:
            num, den = (cv2.resize(a, (w, h), interpolation=cv2.INTER_LINEAR) for a in (num, den))
        ok = np.isnan(out) & (den > 1e-3)
        out[ok] = num[ok] / den[ok]
    rest = np.isnan(out)
    out[rest] = out[~rest].max() if (~rest).any() else 1.0
    return out


def shift_errors(image: np.ndarray, known: np.ndarray, offset: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Root mean squared colour difference in [0, 1] between each known texel ``p`` and the
    known texels ``p + offset`` and ``p - offset`` ``(h, w) float32``, and where it is
    defined ``(h, w) bool``: where the texture repeats under this offset."""
    h, w = known.shape
    colour = image.astype(np.float32) / 255.0
    total, count = np.zeros((h, w), np.float32), np.zeros((h, w), np.float32)
    for sign in (1, -1):
        dy, dx = sign * offset[0], sign * offset[1]
        shift = np.array([[1, 0, -dx], [0, 1, -dy]], np.float32)  # out(p) = in(p + offset)
        moved = cv2.warpAffine(colour, shift, (w, h), flags=cv2.INTER_NEAREST)
        both = known & (cv2.warpAffine(known.astype(np.uint8), shift, (w, h), flags=cv2.INTER_NEAREST) > 0)
        total += colour_sum((colour - moved) ** 2) / 3 * both
        count += both
    return np.sqrt(total / np.maximum(count, 1)), count > 0


def diffusion_errors(image: np.ndarray, ring: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Root mean squared error in [0, 1] of Navier-Stokes on the ``ring`` of
    :func:`ring_diffusion` ``(h, w) float32``, and the ring ``(h, w) bool``."""
    band, diffused = ring
    error = colour_sum((diffused.astype(np.float32) - image.astype(np.float32)) ** 2) / 3
    return np.sqrt(error) / 255.0, band


def candidate_sources(
    offsets: list[tuple[int, int]], trusted: bool, copies: int = COPIES
) -> list[tuple[int, int] | None]:
    """What each fill of :func:`fill_candidates` copies along, for the ``offsets`` and
    ``trusted`` of :func:`search_offsets`: an offset, or None for Navier-Stokes."""
    copied: list[tuple[int, int] | None] = list(offsets[:copies]) or [None]
    copied += copied[-1:] * (copies - len(copied))
    return [offsets[0] if trusted and offsets else None, None, *copied]


def candidate_fills(
    image: np.ndarray,
    known: np.ndarray,
    hole: np.ndarray,
    offsets: list[tuple[int, int]],
    trusted: bool,
    copies: int = COPIES,
    keep: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The fills of :func:`fill_candidates` for the ``offsets`` and ``trusted`` of
    :func:`search_offsets`, and their source distances; only those where ``keep (2 + copies,)
    bool`` (the others stay zero), and Navier-Stokes only when one of them needs it."""
    h, w = hole.shape
    sources = candidate_sources(offsets, trusted, copies)
    keep = np.ones(len(sources), bool) if keep is None else keep
    depth = cv2.distanceTransform(hole.astype(np.uint8), cv2.DIST_L2, 3)
    fills, distance = np.zeros((len(sources), h, w, 3), np.uint8), np.zeros((len(sources), h, w), np.float32)
    made: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    diffused: list[np.ndarray] = []

    def diffusion() -> np.ndarray:
        if not diffused:
            diffused.append(diffuse(image, hole))
        return diffused[0]

    for j in np.flatnonzero(keep):
        d = sources[j]
        if d is None:
            fills[j], distance[j] = diffusion(), depth
            continue
        if d not in made:
            made[d] = copy_along(image, known, hole, d)
        copied, left, steps = made[d]
        distance[j] = _distance(depth, left, steps, d)
        # the offset fill diffuses what its copy misses from the copy (as offset_fill does); the
        # other copies take Navier-Stokes from the hole's border there: one diffusion a crop
        fills[j] = diffuse_rest(copied.copy(), left) if j == 0 else copied
        if j > 0 and left.any():
            put(fills[j], diffusion(), left)
    return fills, distance


def ring_scores(image: np.ndarray, known: np.ndarray, search: Search, copies: int = COPIES) -> np.ndarray:
    """How each fill of :func:`fill_candidates` does on the panel as a whole: the mean squared
    colour error ``(2 + copies,) float64`` (0-255 scale) on the ring of ``search.ring`` (which
    must be set), the ring filled as if it were part of the hole (the copies from beyond it,
    Navier-Stokes where they do not reach)."""
    if search.ring is None:
        raise ValueError("ring_scores needs search.ring (offset_fill.ring_diffusion)")
    band, diffused = search.ring
    sources = candidate_sources(search.offsets, search.trusted, copies)
    if not band.any():
        return np.zeros(len(sources))
    truth = image[band].astype(np.float32)
    scores: dict[tuple[int, int] | None, float] = {}
    for d in sources:
        if d in scores:
            continue
        filled = diffused[band]
        if d is not None:  # the walk passes through the hole: only the ring texels are targets
            copied, missed, _ = copy_along(image, known & ~band, band, d)
            filled = np.where(missed[band][:, None], filled, copied[band])
        scores[d] = float(colour_sum((filled.astype(np.float32) - truth) ** 2).mean() / 3)
    return np.array([scores[d] for d in sources])


def scored_search(
    image: np.ndarray, known: np.ndarray, hole: np.ndarray, copies: int = COPIES
) -> tuple[Search, np.ndarray]:
    """:func:`search_offsets` for the candidates of a crop ``(h, w, 3) uint8``, its ring made
    here at the crop's resolution when the search did not make it, and the candidates'
    :func:`ring_scores` ``(2 + copies,)`` on it."""
    search = search_offsets(image, known, hole, copies)
    if search.ring is None:
        search = search._replace(ring=ring_diffusion(image, known, hole))
    return search, ring_scores(image, known, search, copies)


def full_size_offsets(
    image: np.ndarray, known: np.ndarray, search: Search, keep: np.ndarray, factor: int
) -> list[tuple[int, int]]:
    """The offsets of a ``search`` made on ``image`` shrunk by ``factor``, at full size: scaled
    up, and those the candidates kept (``keep (2 + copies,) bool``) copy along refined within
    ``factor - 1`` texels (the others are not made, so not worth refining)."""
    if factor == 1:
        return search.offsets
    sources = candidate_sources(search.offsets, search.trusted, len(keep) - 2)
    used = list(dict.fromkeys(d for d, k in zip(sources, keep, strict=True) if k and d is not None))
    scaled = {d: (d[0] * factor, d[1] * factor) for d in search.offsets}
    refined = dict(zip(used, refine_offsets(image, known, [scaled[d] for d in used], factor - 1), strict=True))
    return [refined.get(d, scaled[d]) for d in search.offsets]


def ring_fill(image: np.ndarray, known: np.ndarray, hole: np.ndarray, factor: int = 1) -> np.ndarray:
    """``image (h, w, 3) uint8`` (unknown texels nearest-filled) with ``hole (h, w) bool`` filled
    by the one candidate that does best on the panel's ring (:func:`ring_scores`, the first
    among equals: the offset fill): the network's choice without the network. Searched and
    scored on the crop shrunk by ``factor``, then only that candidate made at full size, as
    ``inpaint_net`` does, so the two differ only in how they choose."""
    small, small_known, small_hole = shrink(image, known, hole, factor)
    search, scores = scored_search(small, small_known & ~small_hole, small_hole)
    best = int(np.argmin(scores))
    keep = np.arange(len(scores)) == best
    offsets = full_size_offsets(image, known, search, keep, factor)
    return candidate_fills(image, known, hole, offsets, search.trusted, keep=keep)[0][best]


def fill_candidates(
    image: np.ndarray, known: np.ndarray, hole: np.ndarray, copies: int = COPIES, search: Search | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The fills the inpainting network chooses from, with the evidence for each.

    ``fills (2 + copies, h, w, 3) uint8``: :func:`offset_fill`'s, Navier-Stokes, then the
    copies along the offsets of :func:`search_offsets` (or of ``search``, its result when
    already known; Navier-Stokes where a copy does not reach; the last fill repeated when
    fewer offsets exist). ``evidence (2 + copies, h, w) float32``: how badly each would have
    done near each texel, spread from where it can be measured (:func:`diffusion_errors`,
    :func:`shift_errors`). ``distance (2 + copies, h, w) float32``: how far in texels each
    hole texel's colour comes from (a copy from a far repeat drifts when the period is not a
    whole number of texels; diffusion blurs deep in a hole).
    """
    offsets, trusted, ring = search if search is not None else search_offsets(image, known, hole, copies)
    fills, distance = candidate_fills(image, known, hole, offsets, trusted, copies)
    evidence: dict[tuple[int, int] | None, np.ndarray] = {}
    for d in candidate_sources(offsets, trusted, copies):
        if d not in evidence:
            if d is None:
                evidence[d] = spread(*diffusion_errors(image, ring or ring_diffusion(image, known, hole)))
            else:
                evidence[d] = spread(*shift_errors(image, known, d))
    return fills, np.stack([evidence[d] for d in candidate_sources(offsets, trusted, copies)]), distance


def network_input(crop: np.ndarray, hole: np.ndarray, known: np.ndarray, search: Search | None = None) -> np.ndarray:
    """The inpainting network's input ``(5n + 1, h, w) float32`` (channels first, as the
    network takes it) for a crop ``(h, w, 3) uint8`` whose unknown texels are already
    nearest-filled: the ``n`` candidate fills of :func:`fill_candidates` (RGB in [0, 1];
    ``search`` as there), their evidence, their source distances (over ``DISTANCE_SCALE``, at
    most 1), then the hole mask."""
    fills, evidence, distance = fill_candidates(crop, known, hole, search=search)
    n, (h, w) = len(fills), hole.shape
    out = np.empty((5 * n + 1, h, w), np.float32)
    out[: 3 * n] = fills.transpose(0, 3, 1, 2).reshape(3 * n, h, w)
    out[: 3 * n] /= 255.0
    out[3 * n : 4 * n] = evidence
    np.minimum(distance / DISTANCE_SCALE, 1, out=out[4 * n : 5 * n])
    out[5 * n] = hole
    return out
