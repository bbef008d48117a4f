"""Extra TPS correspondences along the garment outline, matched by arc length.

Between two consecutive landmarks that both lie on the silhouette (a cuff edge, a side seam,
the hem), points of the photo's garment contour are matched to points of the canonical
view's contour at the same fraction of arc length. A segment is skipped when either landmark
is unusable, sits far from its contour, or the photo's arc detours (an arm or hair in front
of the edge makes the contour run around the occluder).
"""

import cv2
import numpy as np

from api_schemas.garments import LANDMARK_NAMES, Category, GarmentType

# The silhouette landmarks in order along the outline. The neckline is left out: in a photo
# the neck hides the back collar that the canonical view (garment alone) shows. A type's
# absent landmarks drop out of the chain (a tank top's armhole runs from shoulder to armpit).
CHAINS = {
    Category.top: (
        "neck_left",
        "shoulder_left",
        "cuff_left_outer",
        "cuff_left_inner",
        "armpit_left",
        "hem_left",
        "hem_center",
        "hem_right",
        "armpit_right",
        "cuff_right_inner",
        "cuff_right_outer",
        "shoulder_right",
        "neck_right",
    ),
    # closed: back to its first landmark
    Category.bottom: (
        "waist_left",
        "hem_left_outer",
        "hem_left_inner",
        "crotch",
        "hem_right_inner",
        "hem_right_outer",
        "waist_right",
        "waist_center",
        "waist_left",
    ),
}


def segments(garment: GarmentType, present: np.ndarray) -> list[tuple[int, int]]:
    """Landmark index pairs ``(a, b)`` that follow each other along the garment's outline,
    for the landmarks the type has (``present (l,) bool``, the category's order)."""
    names = LANDMARK_NAMES[garment]
    chain = [names.index(n) for n in CHAINS[garment.category] if present[names.index(n)]]
    return list(zip(chain[:-1], chain[1:], strict=True))


def outer_contour(mask: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
    """The outer contour ``(k, 2) float`` (pixel centres) of the largest blob of ``mask``,
    or of the blob nearest to the points ``near (n, 2)``; counter-clockwise on screen.
    Empty ``(0, 2)`` when the mask is empty."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros((0, 2))
    if near is not None and len(near):

        def score(c):
            inside = [cv2.pointPolygonTest(c, (float(x), float(y)), False) >= 0 for x, y in near]
            return (sum(inside), cv2.contourArea(c))

        best = max(contours, key=score)
    else:
        best = max(contours, key=cv2.contourArea)
    pts = best[:, 0, :].astype(np.float64) + 0.5
    x, y = pts[:, 0], pts[:, 1]
    if np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0:  # clockwise on screen (y down)
        pts = pts[::-1]
    return pts


def _arc(contour: np.ndarray, i: int, j: int) -> np.ndarray:
    """Contour points from index i forward to j, inclusive."""
    if j >= i:
        return contour[i : j + 1]
    return np.vstack([contour[i:], contour[: j + 1]])


def _length(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def _sample(points: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    s = _length(points)
    t = fractions * s[-1]
    return np.column_stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])])


def outline_correspondences(
    garment: GarmentType,
    canon_contour: np.ndarray,
    canon_landmarks: np.ndarray,
    photo_contour: np.ndarray,
    photo_landmarks: np.ndarray,
    usable: np.ndarray,
    per_segment: int = 6,
    snap: float = 0.04,
    detour: float = 1.6,
) -> tuple[np.ndarray, np.ndarray]:
    """Matched outline points ``canon (m, 2)``, ``photo (m, 2)``.

    ``*_landmarks (l, 2)`` in each image's pixels, ``usable (l,) bool`` (visible and
    confident photo landmarks). ``snap``: how far a landmark may lie from its contour, as a
    fraction of the contour's bounding-box diagonal. ``detour``: the largest ratio of the
    photo's arc/chord to the canonical arc/chord before a segment counts as occluded.
    """
    canon_out, photo_out = [], []
    if len(canon_contour) < 8 or len(photo_contour) < 8:
        return np.zeros((0, 2)), np.zeros((0, 2))
    fractions = (np.arange(per_segment) + 1) / (per_segment + 1)

    def nearest(contour, point):
        d = np.linalg.norm(contour - point, axis=1)
        k = int(d.argmin())
        return k, d[k]

    limits = [snap * np.linalg.norm(c.max(0) - c.min(0)) for c in (canon_contour, photo_contour)]
    for ia, ib in segments(garment, np.isfinite(canon_landmarks).all(1)):
        if not (usable[ia] and usable[ib]):
            continue
        (ca, da), (cb, db) = nearest(canon_contour, canon_landmarks[ia]), nearest(canon_contour, canon_landmarks[ib])
        (pa, ea), (pb, eb) = nearest(photo_contour, photo_landmarks[ia]), nearest(photo_contour, photo_landmarks[ib])
        if max(da, db) > limits[0] or max(ea, eb) > limits[1] or ca == cb or pa == pb:
            continue
        forward = _arc(canon_contour, ca, cb)
        backward = _arc(canon_contour, cb, ca)[::-1]
        canon_arc, reverse = (forward, False) if len(forward) <= len(backward) else (backward, True)
        photo_arc = _arc(photo_contour, pb, pa)[::-1] if reverse else _arc(photo_contour, pa, pb)
        chord_c = np.linalg.norm(canon_arc[-1] - canon_arc[0])
        chord_p = np.linalg.norm(photo_arc[-1] - photo_arc[0])
        if chord_c < 1e-6 or chord_p < 1e-6:
            continue
        ratio_c = _length(canon_arc)[-1] / chord_c
        ratio_p = _length(photo_arc)[-1] / chord_p
        if ratio_p > detour * ratio_c:
            continue
        canon_out.append(_sample(canon_arc, fractions))
        photo_out.append(_sample(photo_arc, fractions))
    if not canon_out:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.vstack(canon_out), np.vstack(photo_out)
