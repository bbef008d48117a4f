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
inpainting network both fills to choose from per texel.

Offsets are ``(dy, dx)`` in texels of the crop, rows down and columns right.
"""

import cv2
import numpy as np

ESTIMATE_SIDE = 320  # offsets are searched on the crop shrunk to at most this side, then refined
MIN_SHIFT = 6  # texels at the search resolution: shorter shifts match any smooth texture
MAX_RATIO = 0.25  # best match error over that of unrelated texels above which we do not copy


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
        return cv2.dft(padded, flags=cv2.DFT_COMPLEX_OUTPUT)

    colour = image.astype(np.float32) / 255.0
    k = known.astype(np.float32)
    fk = spectrum(k)
    pairs = _correlate(fk, fk)
    squares = _correlate(spectrum((colour**2).sum(axis=-1) * k), fk)
    # sum over pairs of |a|^2 + |b|^2 - 2 a.b; the |b|^2 term is the |a|^2 one at -d
    total = squares + np.roll(squares[::-1, ::-1], 1, axis=(0, 1))
    for c in range(3):
        fc = spectrum(colour[..., c] * k)
        total -= 2 * _correlate(fc, fc)
    reach = _correlate(spectrum(hole.astype(np.float32)), fk)
    return np.maximum(total, 0) / np.maximum(pairs, 1.0) / 3, pairs, reach


def _shift_error(image: np.ndarray, known: np.ndarray, dy: int, dx: int, step: int = 2) -> float:
    """Mean squared difference between known texels ``p`` and ``p + (dy, dx)`` (every
    ``step``-th row and column)."""
    h, w = known.shape
    a = (slice(max(0, -dy), h - max(0, dy), step), slice(max(0, -dx), w - max(0, dx), step))
    b = (slice(max(0, dy), h - max(0, -dy), step), slice(max(0, dx), w - max(0, -dx), step))
    both = known[a] & known[b]
    if both.sum() < 16:
        return np.inf
    diff = image[a][both].astype(np.float32) - image[b][both].astype(np.float32)
    return float((diff**2).mean() / 255.0**2)


def best_offset(image: np.ndarray, known: np.ndarray, hole: np.ndarray, candidates: int = 8) -> tuple[tuple[int, int], float] | None:
    """The offset ``(dy, dx)`` under which the known texels repeat best, and its match error
    relative to that of unrelated texels (0 perfect, about 1 no repetition); None when no
    offset overlaps enough of the known texels and reaches enough of the hole.

    Of the offsets that match about as well as the best (a plain area matches under every
    shift), the shortest wins: the nearest repeat is the likeliest to continue into the hole.
    """
    if not known.any() or not hole.any():
        return None
    error, pairs, reach = match_errors(image, known, hole)
    dy = np.fft.fftfreq(error.shape[0], 1.0 / error.shape[0]).round().astype(int)
    dx = np.fft.fftfreq(error.shape[1], 1.0 / error.shape[1]).round().astype(int)
    usable = ((pairs >= 0.2 * known.sum()) & (reach >= 0.05 * hole.sum())
              & (np.hypot(dy[:, None], dx[None, :]) >= MIN_SHIFT))
    if not usable.any():
        return None
    colour = image[known].astype(np.float64) / 255.0
    unrelated = max(2 * colour.var(axis=0).mean(), 1e-6)  # E|a - b|^2 for independent texels
    score = np.where(usable, error, np.inf).astype(np.float32)
    minima = usable & (score <= cv2.erode(score, np.ones((5, 5), np.uint8)))
    ys, xs = np.nonzero(minima)
    values, lengths = score[ys, xs], np.hypot(dy[ys], dx[xs])
    near = values <= values.min() + 0.02 * unrelated + 1e-5
    j = np.lexsort((np.where(near, lengths, values), ~near))[0]  # the shortest of the near-best
    return (int(dy[ys[j]]), int(dx[xs[j]])), float(values[j]) / unrelated


def refine_offset(image: np.ndarray, known: np.ndarray, offset: tuple[int, int], radius: int) -> tuple[int, int]:
    """The offset within ``radius`` texels of ``offset`` with the least match error."""
    shifts = [(offset[0] + a, offset[1] + b) for a in range(-radius, radius + 1) for b in range(-radius, radius + 1)]
    return min(shifts, key=lambda d: _shift_error(image, known, *d))


def copy_along(image: np.ndarray, known: np.ndarray, hole: np.ndarray, offset: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Every hole texel ``p`` takes the colour of the nearest known texel ``p + k * offset``
    (``k`` = 1, -1, 2, -2, ...) inside the crop. Returns the image and the hole texels that
    no such texel reaches."""
    out = image.copy()
    h, w = hole.shape
    ys, xs = np.nonzero(hole & ~known)
    dy, dx = offset
    k = 1
    while len(ys) and k * max(abs(dy), abs(dx)) < max(h, w):
        for step in (k, -k):
            sy, sx = ys + step * dy, xs + step * dx
            ok = (sy >= 0) & (sy < h) & (sx >= 0) & (sx < w)
            ok[ok] = known[sy[ok], sx[ok]]
            out[ys[ok], xs[ok]] = image[sy[ok], sx[ok]]
            ys, xs = ys[~ok], xs[~ok]
        k += 1
    left = np.zeros_like(hole)
    left[ys, xs] = True
    return out, left


def ring_errors(image: np.ndarray, known: np.ndarray, hole: np.ndarray, offset: tuple[int, int],
                ring: int = 4) -> tuple[float, float]:
    """Mean squared error of the copy and of Navier-Stokes on a ring of known texels around
    the hole, each filled as if it were part of the hole: which fill to trust here."""
    band = cv2.dilate(hole.astype(np.uint8), np.ones((2 * ring + 1, 2 * ring + 1), np.uint8)).astype(bool) & known
    copied, missed = copy_along(image, known & ~band, hole | band, offset)
    diffused = cv2.inpaint(image, (hole | band).astype(np.uint8), 3, cv2.INPAINT_NS)
    scored = band & ~missed
    if scored.sum() < 0.5 * band.sum():
        return np.inf, 0.0
    truth = image[scored].astype(np.float32)
    return (float(((copied[scored] - truth) ** 2).mean()),
            float(((diffused[scored] - truth) ** 2).mean()))


def find_offset(image: np.ndarray, known: np.ndarray, hole: np.ndarray, max_ratio: float = MAX_RATIO,
                check_ring: bool = True) -> tuple[int, int] | None:
    """The offset to copy the hole from, or None where copying should not be trusted.

    Searched (and, with ``check_ring``, the copy checked against Navier-Stokes on a ring of
    known texels) on the crop shrunk to at most ``ESTIMATE_SIDE``, then refined at full
    resolution. None where the texture does not repeat (best match worse than ``max_ratio``)
    or diffusion does better on the ring.
    """
    h, w = hole.shape
    factor = max(1, int(np.ceil(max(h, w) / ESTIMATE_SIDE)))
    small, small_known, small_hole = image, known, hole
    if factor > 1:
        size = (max(1, w // factor), max(1, h // factor))
        small = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
        small_known = cv2.resize(known.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
        small_hole = cv2.resize(hole.astype(np.uint8), size, interpolation=cv2.INTER_AREA) > 0
    found = best_offset(small, small_known, small_hole)
    if found is None or found[1] > max_ratio:
        return None
    if check_ring:
        copy_error, diffusion_error = ring_errors(small, small_known, small_hole, found[0])
        if copy_error >= diffusion_error:
            return None
    offset = found[0]
    if factor > 1:
        offset = refine_offset(image, known, (offset[0] * factor, offset[1] * factor), factor - 1)
    return offset


def offset_fill(image: np.ndarray, known: np.ndarray, hole: np.ndarray, max_ratio: float = MAX_RATIO) -> np.ndarray:
    """Fill ``hole (h, w) bool`` of ``image (h, w, 3) uint8`` from the texture's own repeats.

    ``known (h, w) bool`` are the texels to copy from (the panel's, not the placeholder
    colours around it). Where :func:`find_offset` finds no trustworthy offset, and for
    texels no copy reaches, Navier-Stokes fills.
    """
    offset = find_offset(image, known, hole, max_ratio)
    if offset is None:
        return cv2.inpaint(image, hole.astype(np.uint8), 3, cv2.INPAINT_NS)
    out, left = copy_along(image, known, hole, offset)
    if left.any():
        out = cv2.inpaint(out, left.astype(np.uint8), 3, cv2.INPAINT_NS)
    return out


def fill_candidates(image: np.ndarray, known: np.ndarray, hole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two fills the inpainting network blends, each ``(h, w, 3) uint8``: the copy along
    the best offset however well it matches (Navier-Stokes where none exists or reaches),
    and Navier-Stokes."""
    diffused = cv2.inpaint(image, hole.astype(np.uint8), 3, cv2.INPAINT_NS)
    offset = find_offset(image, known, hole, max_ratio=np.inf, check_ring=False)
    if offset is None:
        return diffused, diffused
    copied, left = copy_along(image, known, hole, offset)
    copied[left] = diffused[left]
    return copied, diffused
