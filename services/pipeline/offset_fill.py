"""Filling holes by copying the texture from where it repeats.

Garment textures are mostly periodic (stripes, checks, plaid, dots, prints on a grid), and
diffusion (Navier-Stokes, Telea) can only blur them across a hole. Following the idea of
He & Sun's "statistics of patch offsets" (ECCV 2012), reduced to the single best
translation: the offset ``d`` under which the panel's known texels best match themselves
(least mean squared difference over the pairs ``p``, ``p + d`` that are both known) is found
with FFT correlations, and every hole texel takes the colour of the nearest known texel along
``+d`` or ``-d``. Where the texture does not repeat (noise, a print) the match is poor, and
where the copy, tried on a ring of known texels around the hole, does worse than diffusion
(a gradient, shading), the hole is left to Navier-Stokes. ``fill_candidates`` gives the
inpainting network fills to choose from per texel: this module's own fill, Navier-Stokes and
the copies along several offsets, each with the evidence of how well it would do there.

Offsets are ``(dy, dx)`` in texels of the crop, rows down and columns right.
"""

from typing import NamedTuple

import cv2
import numpy as np

from services.pipeline.atlas import put

ESTIMATE_SIDE = 320  # offsets are searched on the crop shrunk to at most this side, then refined
MIN_SHIFT = 6  # texels at the search resolution: shorter shifts match any smooth texture
MAX_RATIO = 0.25  # best match error over that of unrelated texels above which we do not copy
REFINE_SAMPLES = 4096  # known texels an offset's refinement compares (16384 gave the same fills)
# Navier-Stokes' neighbourhood, texels. 2 rather than 3: ring's hole PSNR 43.16 vs 43.23 dB on 38
# garments of the texture photos at a 1024 atlas, at 84 % of the time (1: 42.92 dB, 76 %).
NS_RADIUS = 2
# :func:`diffuse` solves the hole deeper than DEEP_BAND texels from its border DEEP_FACTOR times
# smaller. ring's hole PSNR on 93 garments of the texture photos at a 1024 atlas: 42.15 dB with the
# whole hole at full size; band 6: factor 2 41.95, 4 42.41, 8 42.42; factor 4: band 3 42.08, 10 42.33.
DEEP_BAND = 6
DEEP_FACTOR = 8


def colour_sum(a: np.ndarray) -> np.ndarray:
    """``a (..., 3)`` summed over its colours (added by hand: numpy's reduction over a short
    last axis is ten times slower)."""
    return a[..., 0] + a[..., 1] + a[..., 2]


def _correlate(fa: np.ndarray, fb: np.ndarray) -> np.ndarray:
    """``sum_p a(p) b(p + d)`` for every offset ``d`` (wrapped indices) from the spectra."""
    return cv2.idft(cv2.mulSpectrums(fb, fa, 0, conjB=True), flags=cv2.DFT_SCALE | cv2.DFT_REAL_OUTPUT)


def match_errors(image: np.ndarray, known: np.ndarray, hole: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean squared colour difference of known texel pairs for every offset.

    ``image (h, w, 3) uint8``, ``known``/``hole (h, w) bool``. Returns ``error``, ``pairs``
    (how many known pairs it averages) and ``reach`` (how many hole texels the offset maps
    onto known ones), each ``(H, W) float32`` over wrapped offsets (``H >= 2h``, ``W >= 2w``:
    no offset wraps onto another).
    """
    h, w = known.shape
    shape = (cv2.getOptimalDFTSize(2 * h), cv2.getOptimalDFTSize(2 * w))

    def spectrum(a: np.ndarray) -> np.ndarray:
        padded = np.zeros(shape, np.float32)
        padded[:h, :w] = a
        return cv2.dft(padded, flags=0, nonzeroRows=h)  # CCS-packed; the zero rows of the padding skipped

    colour = image.astype(np.float32) / 255.0
    k = known.astype(np.float32)
    fk = spectrum(k)
    pairs = _correlate(fk, fk)
    squares = _correlate(spectrum(colour_sum(colour**2) * k), fk)
    # sum over pairs of |a|^2 + |b|^2 - 2 a.b; the |b|^2 term is the |a|^2 one at -d
    total = squares + np.roll(squares[::-1, ::-1], 1, axis=(0, 1))
    # the colours' correlations summed as spectra: one inverse transform instead of three
    fcs = [spectrum(colour[..., c] * k) for c in range(3)]
    cross: np.ndarray = cv2.mulSpectrums(fcs[0], fcs[0], 0, conjB=True)
    for fc in fcs[1:]:
        cross += cv2.mulSpectrums(fc, fc, 0, conjB=True)
    total -= 2 * cv2.idft(cross, flags=cv2.DFT_SCALE | cv2.DFT_REAL_OUTPUT)
    reach = _correlate(spectrum(hole.astype(np.float32)), fk)
    return np.maximum(total, 0) / np.maximum(pairs, 1.0) / 3, pairs, reach


def _offset_minima(
    image: np.ndarray, known: np.ndarray, hole: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float] | None:
    """The local minima of the match error over usable offsets: ``offsets (n, 2) int``,
    their ``errors (n,)`` and ``lengths (n,)``, and the error of unrelated texels; None when
    no offset overlaps enough of the known texels and reaches enough of the hole."""
    if not known.any() or not hole.any():
        return None
    error, pairs, reach = match_errors(image, known, hole)
    dy = np.fft.fftfreq(error.shape[0], 1.0 / error.shape[0]).round().astype(int)
    dx = np.fft.fftfreq(error.shape[1], 1.0 / error.shape[1]).round().astype(int)
    usable = (
        (pairs >= 0.2 * known.sum()) & (reach >= 0.05 * hole.sum()) & (np.hypot(dy[:, None], dx[None, :]) >= MIN_SHIFT)
    )
    if not usable.any():
        return None
    colour = image[known].astype(np.float64) / 255.0
    unrelated = max(2 * colour.var(axis=0).mean(), 1e-6)  # E|a - b|^2 for independent texels
    score = np.where(usable, error, np.inf).astype(np.float32)
    minima = usable & (score <= cv2.erode(score, np.ones((5, 5), np.uint8)))
    ys, xs = np.nonzero(minima)
    return (np.column_stack([dy[ys], dx[xs]]), score[ys, xs].astype(np.float64), np.hypot(dy[ys], dx[xs]), unrelated)


def best_offset(image: np.ndarray, known: np.ndarray, hole: np.ndarray) -> tuple[tuple[int, int], float] | None:
    """The offset ``(dy, dx)`` under which the known texels repeat best, and its match error
    relative to that of unrelated texels (0 perfect, about 1 no repetition); None when no
    offset overlaps enough of the known texels and reaches enough of the hole.

    Of the offsets that match about as well as the best (a plain area matches under every
    shift), the shortest wins: the nearest repeat is the likeliest to continue into the hole.
    """
    found = _offset_minima(image, known, hole)
    if found is None:
        return None
    offsets, values, lengths, unrelated = found
    j = _shortest_near_best(values, lengths, unrelated)
    return (int(offsets[j, 0]), int(offsets[j, 1])), float(values[j]) / unrelated


def _shortest_near_best(values: np.ndarray, lengths: np.ndarray, unrelated: float) -> int:
    near = values <= values.min() + 0.02 * unrelated + 1e-5
    return int(np.lexsort((np.where(near, lengths, values), ~near))[0])


def shrink(
    image: np.ndarray, known: np.ndarray, hole: np.ndarray, factor: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The crop, its known texels and its hole, ``factor`` times smaller: a texel more than
    half hole is a hole (the 0/1 mask's area average, rounded; a texel with any hole in it a
    hole measured 42.42 -> 41.95 dB of ring's hole PSNR on 93 garments of the texture photos)."""
    if factor == 1:
        return image, known, hole
    h, w = hole.shape
    size = (max(1, w // factor), max(1, h // factor))
    return (
        cv2.resize(image, size, interpolation=cv2.INTER_AREA),
        cv2.resize(known.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0,
        cv2.resize(hole.astype(np.uint8), size, interpolation=cv2.INTER_AREA) > 0,
    )


def refine_offsets(
    image: np.ndarray, known: np.ndarray, offsets: list[tuple[int, int]], radius: int, samples: int = REFINE_SAMPLES
) -> list[tuple[int, int]]:
    """Each of ``offsets`` moved to the offset within ``radius`` texels of it under which
    known texels best match (least mean squared difference over ``samples`` random known
    texels ``p`` whose ``p + d`` is known too; the nearest to the given offset among equals)."""
    h, w = known.shape
    ys, xs = np.nonzero(known)
    if len(ys) > samples:  # random, not every k-th: a regular sampling ties shifts on regular patterns
        pick = np.random.default_rng(0).integers(0, len(ys), samples)
        ys, xs = ys[pick], xs[pick]
    flat_known, flat_colour = known.ravel(), image.reshape(-1, image.shape[-1]).astype(np.float32)
    colour = flat_colour[ys * w + xs]
    steps = np.arange(-radius, radius + 1)
    ay, ax = (a.ravel() for a in np.meshgrid(steps, steps, indexing="ij"))
    out = []
    for dy, dx in offsets:
        sy, sx = ys[None] + (dy + ay)[:, None], xs[None] + (dx + ax)[:, None]  # (shifts, samples)
        index = np.clip(sy, 0, h - 1) * w + np.clip(sx, 0, w - 1)
        ok = (sy >= 0) & (sy < h) & (sx >= 0) & (sx < w) & flat_known[index]
        squared = colour_sum((flat_colour[index] - colour[None]) ** 2)
        count = ok.sum(axis=1)
        error = np.where(count >= 16, (squared * ok).sum(axis=1) / np.maximum(count, 1), np.inf)
        best = np.lexsort((np.abs(ay) + np.abs(ax), error))[0]
        out.append((int(dy + ay[best]), int(dx + ax[best])))
    return out


def copy_along(
    image: np.ndarray, known: np.ndarray, hole: np.ndarray, offset: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every hole texel ``p`` takes the colour of the nearest known texel ``p + k * offset``
    (``k`` = 1, -1, 2, -2, ...) inside the crop. Returns the image, the hole texels that no
    such texel reaches, and ``|k| (h, w) int32`` of the texels reached (0 elsewhere)."""
    h, w = hole.shape
    out = image.copy()
    flat_image, flat_out, flat_known = image.reshape(h * w, -1), out.reshape(h * w, -1), known.ravel()
    steps, left = np.zeros(h * w, np.int32), np.zeros(h * w, bool)
    ys, xs = np.nonzero(hole & ~known)
    dy, dx = offset
    k = 1
    while len(ys) and k * max(abs(dy), abs(dx)) < max(h, w):
        found, alive = np.zeros(len(ys), bool), np.zeros(len(ys), bool)
        source = np.zeros(len(ys), np.int64)
        for step in (k, -k):  # +k first among equally near repeats
            sy, sx = ys + step * dy, xs + step * dx
            inside = (sy >= 0) & (sy < h) & (sx >= 0) & (sx < w)
            alive |= inside
            at = np.where(inside, sy * w + sx, 0)
            new = ~found & inside & flat_known[at]
            source[new], found = at[new], found | new
        target = ys[found] * w + xs[found]
        flat_out[target], steps[target] = flat_image[source[found]], k
        left[ys[~alive] * w + xs[~alive]] = True  # both rays have left the crop: they never come back
        keep = alive & ~found
        ys, xs = ys[keep], xs[keep]
        k += 1
    left[ys * w + xs] = True
    left, steps = left.reshape(h, w), steps.reshape(h, w)
    return out, left, steps


RING = 4  # texels: the ring of known texels around a hole on which fills are tried


def ring_diffusion(image: np.ndarray, known: np.ndarray, hole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ring ``(h, w) bool`` of known texels within ``RING`` of the hole, and Navier-Stokes
    over the hole and the ring ``(h, w, 3) uint8``, as if the ring were part of the hole."""
    band = cv2.dilate(hole.astype(np.uint8), np.ones((2 * RING + 1, 2 * RING + 1), np.uint8)).astype(bool) & known
    return band, diffuse(image, hole | band)


def ring_errors(
    image: np.ndarray, known: np.ndarray, hole: np.ndarray, offset: tuple[int, int], ring: tuple[np.ndarray, np.ndarray]
) -> tuple[float, float]:
    """Mean squared error of the copy and of Navier-Stokes on the ``ring`` of
    :func:`ring_diffusion`, each filled as if it were part of the hole: which fill to trust here."""
    band, diffused = ring
    copied, missed, _ = copy_along(image, known & ~band, hole | band, offset)
    scored = band & ~missed
    if scored.sum() < 0.5 * band.sum():
        return np.inf, 0.0
    truth = image[scored].astype(np.float32)
    return (float(((copied[scored] - truth) ** 2).mean()), float(((diffused[scored] - truth) ** 2).mean()))


def diffuse(image: np.ndarray, hole: np.ndarray) -> np.ndarray:
    """``image (h, w, 3) uint8`` with ``hole (h, w) bool`` filled by Navier-Stokes
    (``NS_RADIUS``): at full size within ``DEEP_BAND`` texels of the hole's border, deeper from
    the same fill of the image ``DEEP_FACTOR`` times smaller. Deep in a hole diffusion is smooth,
    and OpenCV's cost grows with the hole's area."""
    mask = hole.astype(np.uint8)
    deep = cv2.distanceTransform(mask, cv2.DIST_L2, 3) > DEEP_BAND
    h, w = hole.shape
    if not deep.any() or min(h, w) < 4 * DEEP_FACTOR:
        return cv2.inpaint(image, mask, NS_RADIUS, cv2.INPAINT_NS)
    size = (w // DEEP_FACTOR, h // DEEP_FACTOR)
    # the small image from known texels only (normalised): what the hole holds is no colour
    known = (~hole).astype(np.float32)
    weight = cv2.resize(known, size, interpolation=cv2.INTER_AREA)
    total = cv2.resize(image.astype(np.float32) * known[..., None], size, interpolation=cv2.INTER_AREA)
    small_hole = weight < 1e-3
    small_image = np.clip(total / np.maximum(weight, 1e-3)[..., None] + 0.5, 0, 255).astype(np.uint8)
    small = cv2.inpaint(small_image, small_hole.astype(np.uint8), NS_RADIUS, cv2.INPAINT_NS)
    out = image.copy()
    put(out, cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR), deep)
    return cv2.inpaint(out, (hole & ~deep).astype(np.uint8), NS_RADIUS, cv2.INPAINT_NS)


class Search(NamedTuple):
    """What :func:`search_offsets` found: the ``offsets`` to copy along, whether the first is
    ``trusted``, and the ring of :func:`ring_diffusion` when it was made at the crop's own
    resolution (None otherwise): the inpainting network's evidence reuses it."""

    offsets: list[tuple[int, int]]
    trusted: bool
    ring: tuple[np.ndarray, np.ndarray] | None = None


def search_offsets(
    image: np.ndarray, known: np.ndarray, hole: np.ndarray, count: int = 1, max_ratio: float = MAX_RATIO
) -> Search:
    """Up to ``count`` offsets to copy the hole from, and whether the first can be trusted.

    The first is that of :func:`best_offset`, the others follow by match error (shorter
    first among equal ones), one of each ``d`` / ``-d`` pair (the copy goes both ways).
    Searched (and the first copy checked against Navier-Stokes on a ring of known texels) on
    the crop shrunk to at most ``ESTIMATE_SIDE``, then refined at full resolution. The first
    is not trusted where the texture does not repeat (its match worse than ``max_ratio``) or
    diffusion does better on the ring.
    """
    h, w = hole.shape
    factor = max(1, int(np.ceil(max(h, w) / ESTIMATE_SIDE)))
    small, small_known, small_hole = shrink(image, known, hole, factor)
    found = _offset_minima(small, small_known, small_hole)
    if found is None:
        return Search([], False)
    offsets, values, lengths, unrelated = found
    first = _shortest_near_best(values, lengths, unrelated)
    out: list[tuple[int, int]] = []
    for j in np.concatenate([[first], np.lexsort((lengths, np.round(values, 5)))]):
        d = (int(offsets[j, 0]), int(offsets[j, 1]))
        if d not in out and (-d[0], -d[1]) not in out:
            out.append(d)
        if len(out) == count:
            break
    trusted, ring = values[first] / unrelated <= max_ratio, None
    if trusted:
        ring = ring_diffusion(small, small_known, small_hole)
        copy_error, diffusion_error = ring_errors(small, small_known, small_hole, out[0], ring)
        trusted = copy_error < diffusion_error
    if factor > 1:
        return Search(
            refine_offsets(image, known, [(a * factor, b * factor) for a, b in out], factor - 1), bool(trusted)
        )
    return Search(out, bool(trusted), ring)


def find_offset(
    image: np.ndarray, known: np.ndarray, hole: np.ndarray, max_ratio: float = MAX_RATIO
) -> tuple[int, int] | None:
    """The offset to copy the hole from, or None where copying should not be trusted
    (:func:`search_offsets`)."""
    found = search_offsets(image, known, hole, 1, max_ratio)
    return found.offsets[0] if found.trusted else None


def offset_fill(image: np.ndarray, known: np.ndarray, hole: np.ndarray, max_ratio: float = MAX_RATIO) -> np.ndarray:
    """Fill ``hole (h, w) bool`` of ``image (h, w, 3) uint8`` from the texture's own repeats.

    ``known (h, w) bool`` are the texels to copy from (the panel's, not the placeholder
    colours around it). Where :func:`find_offset` finds no trustworthy offset, and for
    texels no copy reaches, Navier-Stokes fills.
    """
    offset = find_offset(image, known, hole, max_ratio)
    if offset is None:
        return diffuse(image, hole)
    return diffuse_rest(*copy_along(image, known, hole, offset)[:2])


def diffuse_rest(copied: np.ndarray, left: np.ndarray) -> np.ndarray:
    """A copy with Navier-Stokes on the texels ``left`` that it did not reach."""
    return diffuse(copied, left) if left.any() else copied
