"""Texture transfer: a photo, its landmarks and segmentation -> the garment's UV atlas.

Backward warping: every atlas texel is mapped to its canonical-view position (exact, see
``views``) and from there into the photo by a Thin-Plate-Spline fitted to the landmarks and,
optionally, to matched points of the garment outline. A texel keeps the photo's colour only
where the photo pixel is of the garment's class and away from its edge (``eroded_mask``; the
landmark model has already given pixels that look like the wearer's skin or hair back to
them, ``lookalike``); arms, hair, other garments and background leave holes for the
inpainting. Texels facing away come from the back photo when there is
one (flipped left-right, so the wearer's left is on the image's right as in a front photo),
else from the front photo by the ``back`` strategy.
"""

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from api_schemas.garments import GARMENT_CLASS
from services.pipeline import atlas as codes
from services.pipeline.albedo import remove_shading
from services.pipeline.correspondence import DenseField
from services.pipeline.outline import outer_contour, outline_correspondences
from services.pipeline.prints import print_mask
from services.pipeline.tps import ThinPlateSpline
from services.pipeline.views import OFF_MESH, CanonicalViews, remap_coordinates

BackStrategy = Literal["plain", "mirror", "copy", "tile", "inpaint"]
# Share of the garment's bounding-box diagonal left out at the edge of its parse: texels there
# take skin, hair or background and are inpainted from the panel instead. Swept with the
# version-9 network (real: `make eval-real`'s texel leak, first 100 model photos; synthetic: the
# front panel's PSNR after the network's fill, 60 texture test photos, predicted landmarks and
# parse, tops / bottoms): 0.015: 0.0084, 15.62 / 14.89 dB; 0.025: 0.0062, 15.67 / 15.00 dB, 10 %
# fewer texels taken; 0.035: 0.0051, 15.72 / 15.15 dB, 19 % fewer. PSNR favours the smooth fill,
# while a wider band loses prints at the edge and narrow sleeves. On all 300 real photos 0.025
# gives 0.0101, over the 1 % the texture may take from elsewhere: 0.03.
EDGE = 0.03


class TransferError(ValueError):
    """The photo cannot be warped (too few usable landmarks, degenerate input)."""


@dataclass(frozen=True)
class TransferOptions:
    outline: bool = True  # add outline correspondences to the landmarks
    per_segment: int = 6  # outline points between two landmarks
    regularization: float = 1e3  # TPS smoothing, in units of U on canonical pixels
    min_confidence: float = 0.2  # landmarks below this are not used
    back: BackStrategy = "plain"  # facing-away texels without a back photo
    # Divide the photo's smooth shading out of the texels (``albedo``). Off by default: on real
    # photos it washes out white knits and lifts black garments to grey (docs/texture_transfer.md).
    albedo: bool = False
    step: int = 8  # TPS evaluated exactly every ``step`` canonical pixels
    # Dense correspondences (``correspondence``), where a field is given: the front-facing
    # garment cells surer than ``dense_scale`` metres, at most ``dense_points`` of them, each
    # with ``dense_regularization`` times its squared scale over ``dense_scale``'s (the spline's
    # smoothing weighs a point by its variance; the landmarks keep ``regularization``). A cell
    # further than ``dense_outlier`` of the garment's diagonal from where the landmarks' spline
    # puts it is dropped: the network is wrong there (an arm read as a sleeve), not the spline.
    dense: bool = True
    dense_scale: float = 0.04
    dense_points: int = 200
    dense_regularization: float = 3e6
    dense_outlier: float = 0.08
    # Texels turned further from the view than this (``CanonicalViews.facing``: a sleeve's fold,
    # the torso's sides) are left to the inpainting: every photo foreshortens them, and a warp
    # smears a pixel or two over all of them. 0, the default: every texel the view sees (at 0.25
    # or 0.4 the filled front atlas lost up to 0.4 dB on synthetic photos; docs/texture_transfer.md).
    min_facing: float = 0.0


@dataclass
class SideWarp:
    """A fitted canonical-view -> photo warp: ``map_x, map_y (h, w) float32``, the photo's
    ``cv2.remap`` coordinates of every canonical pixel, and the TPS correspondences used."""

    map_x: np.ndarray
    map_y: np.ndarray
    controls: int
    outline_points: int
    dense_points: int = 0

    def remap(self, canonical: np.ndarray) -> np.ndarray:
        """Photo ``cv2.remap`` coordinates ``(..., 2) float32`` of canonical ``cv2.remap``
        coordinates (``OFF_MESH`` stays far outside the photo)."""
        # Two one-channel remaps: OpenCV's two-channel float remap is several times slower.
        args = (canonical, None, cv2.INTER_LINEAR, None, cv2.BORDER_CONSTANT, OFF_MESH)
        return np.dstack([cv2.remap(self.map_x, *args), cv2.remap(self.map_y, *args)])

    def at(self, canonical_xy: np.ndarray) -> np.ndarray:
        """Photo positions ``(..., 2)`` (pixel centres) of canonical positions; NaN stays NaN."""
        xy = self.remap(remap_coordinates(canonical_xy)) + 0.5
        xy[np.isnan(canonical_xy[..., 0])] = np.nan
        return xy


@dataclass
class Transfer:
    atlas: np.ndarray  # (s, s, 3) uint8, holes black
    source: np.ndarray  # (s, s) uint8 codes of ``atlas`` (HOLE, SEEN, SEEN_BACK, COPIED, OUTSIDE)
    front: SideWarp
    back: SideWarp | None
    back_error: str | None = None  # why a given back photo was not used


def fit_warp(
    views: CanonicalViews,
    landmarks: np.ndarray,
    segmentation: np.ndarray,
    options: TransferOptions,
    dense: DenseField | None = None,
    garment_usable: np.ndarray | None = None,
) -> SideWarp:
    """TPS from the canonical view to the photo, evaluated over the canonical image.

    ``landmarks (l, 4)``: x, y, visibility, confidence in photo pixels;
    ``segmentation (h, w) uint8`` class ids of the photo; ``dense``: the photo's dense
    correspondence, whose confident cells join the landmarks (``TransferOptions.dense``) where
    the photo's garment is usable (``garment_usable``, :func:`eroded_mask`; made here when not given).
    """
    landmarks = np.asarray(landmarks, np.float64)
    if landmarks.shape != (len(views.landmarks), 4):
        raise TransferError(f"expected landmarks of shape ({len(views.landmarks)}, 4), got {landmarks.shape}")
    # The type's absent landmarks (a tank top's cuffs) have no canonical position.
    present = np.isfinite(views.landmarks).all(1)
    confident = (landmarks[:, 2] > 0) & (landmarks[:, 3] >= options.min_confidence)
    usable = present & confident & np.isfinite(landmarks[:, :2]).all(1)
    if usable.sum() < 3:
        raise TransferError(f"only {int(usable.sum())} usable landmarks for {views.garment.value}; at least 3 needed")
    src, dst = views.landmarks[usable], landmarks[usable, :2]
    garment = segmentation == GARMENT_CLASS[views.garment]
    outline_points = 0
    if options.outline:
        photo_contour = outer_contour(garment, near=dst)
        canon_contour = outer_contour(views.silhouette)
        on_edge = usable & (landmarks[:, 2] == 2)
        c, p = outline_correspondences(
            views.garment,
            canon_contour,
            views.landmarks,
            photo_contour,
            landmarks[:, :2],
            on_edge,
            per_segment=options.per_segment,
        )
        src, dst = np.vstack([src, c]), np.vstack([dst, p])
        outline_points = len(c)
    regularization = np.full(len(src), options.regularization)
    dense_points = 0
    if dense is not None and options.dense:
        mask = (eroded_mask(garment) if garment_usable is None else garment_usable).astype(bool)
        c, p, scale = dense.points(views, mask, options.dense_scale, options.dense_points)
        if len(c):
            _, _, w, h = cv2.boundingRect(garment.astype(np.uint8))
            off = np.linalg.norm(ThinPlateSpline(src, dst, regularization)(c) - p, axis=1)
            near = off <= options.dense_outlier * float(np.hypot(w, h))
            c, p, scale = c[near], p[near], scale[near]
        src, dst = np.vstack([src, c]), np.vstack([dst, p])
        weights = options.dense_regularization * (scale / options.dense_scale) ** 2
        regularization = np.concatenate([regularization, weights])
        dense_points = len(c)
    tps = ThinPlateSpline(src, dst, regularization)
    map_x, map_y = tps.dense_map(views.shape, options.step)
    return SideWarp(
        map_x=map_x - 0.5,
        map_y=map_y - 0.5,
        controls=len(src),
        outline_points=outline_points,
        dense_points=dense_points,
    )


def sample(photo: np.ndarray, usable: np.ndarray, coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Colours ``(s, s, 3) uint8`` of ``photo`` at ``cv2.remap`` coordinates ``coords
    (s, s, 2)``, and where the photo pixel there is ``usable`` (:func:`eroded_mask`, ``(h, w)
    uint8``) ``(s, s) bool``."""
    map_x, map_y = cv2.convertMaps(coords[..., 0], coords[..., 1], cv2.CV_16SC2)  # one conversion, two lookups
    colour = cv2.remap(photo, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    ok = cv2.remap(usable, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return colour, ok.astype(bool)


def eroded_mask(mask: np.ndarray) -> np.ndarray:
    """``mask (h, w) bool`` less a band of ``EDGE`` of its bounding box's diagonal (1 pixel at
    least) at its edge, ``(h, w) uint8``: bilinear samples there mix in the neighbour's colour,
    and a parse's edge is where a neck, an arm or the background is called garment."""
    m = mask.astype(np.uint8)
    _, _, w, h = cv2.boundingRect(m)
    r = max(1, round(EDGE * float(np.hypot(w, h))))
    # Kept where the nearest pixel off the mask is further than r: an erosion by a disc, in a
    # time that does not grow with r (OpenCV's erosion by a disc of 30 pixels took 70-140 ms on
    # a 1024x1365 photo, and the band grows with the photo).
    return (cv2.distanceTransform(m, cv2.DIST_L2, cv2.DIST_MASK_5) > r).astype(np.uint8)


def tile_patch(atlas: np.ndarray, known: np.ndarray, panel: np.ndarray, max_size: int = 128) -> np.ndarray | None:
    """The largest square of known texels (at most ``max_size``) within one panel, or None."""
    best = None
    for p in np.unique(panel[panel >= 0]):
        ok = (known & (panel == p)).astype(np.uint8)
        if not ok.any():
            continue
        dist = cv2.distanceTransform(ok, cv2.DIST_C, 3)
        y, x = np.unravel_index(int(dist.argmax()), dist.shape)
        r = int(min(dist[y, x] - 1, max_size // 2))
        if r >= 4 and (best is None or r > best[0]):
            best = (r, y, x)
    if best is None:
        return None
    r, y, x = best
    return atlas[y - r : y + r, x - r : x + r]


def tile(patch: np.ndarray, size: int) -> np.ndarray:
    """``(size, size, 3)`` of mirror-tiled ``patch``, seamless at the tile edges."""
    block = np.vstack([np.hstack([patch, patch[:, ::-1]]), np.hstack([patch[::-1], patch[::-1, ::-1]])])
    reps = -(-size // block.shape[0]), -(-size // block.shape[1])
    return np.tile(block, (*reps, 1))[:size, :size]


def transfer(
    views: CanonicalViews,
    photo: np.ndarray,
    landmarks: np.ndarray,
    segmentation: np.ndarray,
    back_photo: np.ndarray | None = None,
    back_landmarks: np.ndarray | None = None,
    back_segmentation: np.ndarray | None = None,
    options: TransferOptions = TransferOptions(),
    dense: DenseField | None = None,
) -> Transfer:
    """Warp ``photo (h, w, 3) uint8`` into the atlas of ``views``' garment.

    The back photo, when given, is already flipped left-right and comes with its own
    landmarks and segmentation (predicted on the flipped image). ``dense``: the front
    photo's dense correspondence (the back photo's warp keeps its landmarks and outline).
    """
    if photo.ndim != 3 or photo.shape[2] != 3 or photo.dtype != np.uint8:
        raise TransferError(f"photo must be (h, w, 3) uint8, got {photo.shape} {photo.dtype}")
    if segmentation.shape != photo.shape[:2]:
        raise TransferError(f"segmentation {segmentation.shape} does not match photo {photo.shape[:2]}")
    garment = segmentation == GARMENT_CLASS[views.garment]
    with ThreadPoolExecutor(1) as pool:
        # a plain back's print mask needs the photo alone: found while the front is warped
        # (OpenCV and numpy release the GIL)
        printed = pool.submit(print_mask, photo, garment) if back_photo is None and options.back == "plain" else None
        s = views.atlas_size
        atlas = np.zeros((s, s, 3), np.uint8)
        source = np.where(views.panel >= 0, codes.HOLE, codes.OUTSIDE).astype(np.uint8)
        faces_view = views.panel >= 0
        if options.min_facing > 0:
            faces_view = faces_view & (views.facing >= options.min_facing)
        usable = eroded_mask(garment)  # the front photo's, for its view, its dense points and a copied back
        front = fit_warp(views, landmarks, segmentation, options, dense, usable)
        colour, ok = sample(photo, usable, front.remap(views.texel_remap))
        seen = ok & views.seen["front"] & faces_view
        codes.put(atlas, colour, seen)
        source[seen] = codes.SEEN
        back_side = views.seen["back"] & faces_view & (source == codes.HOLE)
        back, back_error = None, None
        if back_photo is not None:
            if back_landmarks is None or back_segmentation is None:
                raise TransferError("a back photo needs its landmarks and segmentation")
            try:
                back = fit_warp(views, back_landmarks, back_segmentation, options)
            except TransferError as exc:  # an unusable back view: the front's strategy instead
                back_error = f"back photo not used: {exc}"
            else:
                back_usable = eroded_mask(back_segmentation == GARMENT_CLASS[views.garment])
                colour, ok = sample(back_photo, back_usable, back.remap(views.texel_remap))
                got = back_side & ok
                codes.put(atlas, colour, got)
                source[got] = codes.SEEN_BACK
        if back is None and options.back in ("mirror", "copy", "plain"):
            # mirror: the back shows the front as if seen through the cloth (the paper's copy);
            # copy: the front's picture as it is, so a print reads the same way round;
            # plain: the copy without the front's prints, their texels left to the inpainting.
            positions = views.texel_remap if options.back == "mirror" else views.mirrored_remap
            coords = front.remap(positions)
            colour, ok = sample(photo, usable, coords)
            if options.back == "plain":  # (a back photo that could not be used: found now)
                prints = (printed.result() if printed is not None else print_mask(photo, garment)).astype(np.uint8)
                ok &= cv2.remap(prints, coords[..., 0], coords[..., 1], cv2.INTER_NEAREST, borderValue=0) == 0
            got = back_side & ok
            codes.put(atlas, colour, got)
            source[got] = codes.COPIED
        elif back is None and options.back == "tile":
            patch = tile_patch(atlas, seen, views.panel)
            if patch is not None:
                tiled = tile(patch, s)
                codes.put(atlas, np.ascontiguousarray(tiled), back_side)
                source[back_side] = codes.COPIED
        if options.albedo:
            atlas = remove_shading(atlas, np.isin(source, (codes.SEEN, codes.SEEN_BACK, codes.COPIED)), views.panel)
        return Transfer(atlas=atlas, source=source, front=front, back=back, back_error=back_error)
