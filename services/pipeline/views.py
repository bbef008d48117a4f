"""Canonical views of a template: where every atlas texel appears in a front and a back view.

The texture transfer warps a photo into the atlas in two steps: atlas texel -> canonical
view (exact, from the template's geometry, computed here) -> photo (a TPS fitted to the
landmarks and the outline, per photo). The canonical view is an orthographic projection of
the template draped on the default avatar in its A-pose, along -Z: pixel
``x = (X - x_min) * scale + margin``, ``y = (y_max - Y) * scale + margin`` (pixel centres at
+0.5, like the photo). The back view uses the same projection seen from behind, so it matches
a back photo flipped left-right (the wearer's left on the image's right, as in a front
photo); visibility is the surface nearest to each camera.
"""

from dataclasses import dataclass
from functools import cached_property, lru_cache

import cv2
import numpy as np

from api_schemas.garments import GarmentType
from services.pipeline.template import GarmentTemplate, load_template

METRES_PER_PIXEL = 0.002  # at a 1024 atlas (about two texels a pixel), scaled with the atlas
SMOOTHING = 20  # Taubin iterations: the drape's wrinkles are not the photo's wrinkles
MARGIN = 16  # pixels around the garment in the canonical image
DEPTH_TOLERANCE = 0.012  # metres: texels this close to the nearest surface count as seen
SIDES = ("front", "back")
OFF_MESH = -1e5  # remap coordinate of texels no face covers: far outside every image


@dataclass(frozen=True)
class CanonicalViews:
    garment: GarmentType
    atlas_size: int
    shape: tuple[int, int]  # (h, w) of the canonical image
    texel_xy: np.ndarray  # (s, s, 2) float32 canonical pixel of every texel, NaN off the mesh
    texel_remap: np.ndarray  # (s, s, 2) float32 the same as ``cv2.remap`` coordinates, OFF_MESH off it
    seen: dict[str, np.ndarray]  # side -> (s, s) bool, texel visible from that side
    panel: np.ndarray  # (s, s) int16 panel index of every texel, -1 between panels
    silhouette: np.ndarray  # (h, w) uint8 0/1, the garment's outline in the canonical view
    landmarks: np.ndarray  # (l, 2) float canonical pixel of each landmark, category order; NaN where absent
    # The projection: canonical x = (X - origin[0]) * pixels_per_metre + MARGIN,
    # y = (origin[1] - Y) * pixels_per_metre + MARGIN, X and Y in metres on the A-posed avatar.
    origin: tuple[float, float] = (0.0, 0.0)
    pixels_per_metre: float = 1.0

    @cached_property
    def mirrored_remap(self) -> np.ndarray:
        """``texel_remap`` mirrored about the garment's centre line ``(s, s, 2) float32``: where
        a copied back samples the front (once per cached view, not per photo)."""
        out = self.texel_xy.copy()
        center = np.nanmean(self.landmarks[:, 0])  # the landmarks come in mirrored pairs (and centre points)
        out[..., 0] = 2 * center - out[..., 0]
        return remap_coordinates(out)

    @cached_property
    def facing(self) -> np.ndarray:
        """``(s, s) float32``: how squarely each texel faces the canonical view, its area there
        over the median of its panel's, averaged over a few texels (the drape's faces stretch
        one by one); about 1 face-on, towards 0 where the surface turns away (a sleeve's fold,
        the torso's sides), 0 off the panels. A photo foreshortens the same texels, and a warp
        stretches a pixel or two of it over all of them."""
        xy = self.texel_xy.astype(np.float64)
        gy, gx = np.asarray(np.gradient(xy, axis=0)), np.asarray(np.gradient(xy, axis=1))
        area = np.abs(gx[..., 0] * gy[..., 1] - gx[..., 1] * gy[..., 0])
        valid = np.isfinite(area)  # not at a panel's edge, whose texels take their neighbours' value
        k = max(3, self.atlas_size // 64) | 1
        total = cv2.blur(np.where(valid, area, 0.0), (k, k))
        count = cv2.blur(valid.astype(np.float64), (k, k))
        smooth = total / np.maximum(count, 1e-9)
        out = np.zeros(self.panel.shape, np.float32)
        for p in np.unique(self.panel[self.panel >= 0]):
            mask = (self.panel == p) & (count > 0)
            out[mask] = smooth[mask] / max(float(np.median(smooth[mask & valid])), 1e-12)
        return out

    def canonical_of(self, metres: np.ndarray) -> np.ndarray:
        """Canonical pixels ``(..., 2)`` of avatar-space positions ``metres (..., 2)`` (X, Y)."""
        m = np.asarray(metres, np.float64)
        return np.stack(
            [
                (m[..., 0] - self.origin[0]) * self.pixels_per_metre + MARGIN,
                (self.origin[1] - m[..., 1]) * self.pixels_per_metre + MARGIN,
            ],
            -1,
        )

    def metres_of(self, canonical_xy: np.ndarray) -> np.ndarray:
        """Avatar-space X, Y ``(..., 2)`` in metres of canonical pixels ``(..., 2)``: the frame
        every type shares (one avatar), which the dense correspondence predicts."""
        c = np.asarray(canonical_xy, np.float64)
        return np.stack(
            [
                (c[..., 0] - MARGIN) / self.pixels_per_metre + self.origin[0],
                self.origin[1] - (c[..., 1] - MARGIN) / self.pixels_per_metre,
            ],
            -1,
        )


def smoothed_vertices(template: GarmentTemplate, iterations: int = SMOOTHING) -> np.ndarray:
    """Draped vertices ``(n, 3) float64`` with the wrinkles smoothed out (Taubin's
    shrink-free smoothing over mesh edges and seams)."""
    import scipy.sparse as sp

    n = len(template.vertices)
    f = template.faces
    edges = np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]], template.seam_pairs])
    adjacency = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    adjacency = ((adjacency + adjacency.T) > 0).astype(np.float64)
    mean = sp.diags(1.0 / np.maximum(np.asarray(adjacency.sum(1)).ravel(), 1)) @ adjacency
    v = template.vertices.astype(np.float64)
    for _ in range(iterations):
        v = v + 0.5 * (mean @ v - v)
        v = v - 0.53 * (mean @ v - v)
    return v


def rasterize_uv(template: GarmentTemplate, size: int, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Surface point (of ``vertices (n, 3)``) at every atlas texel centre:
    ``xyz (s, s, 3) float32`` (NaN where no face covers the texel) and ``face (s, s) int32``
    (-1 there)."""
    face_id = np.zeros((size, size), np.int32)
    corners = np.round((template.uv[template.faces] * size - 0.5) * 16).astype(np.int32)  # 4 bits sub-pixel
    for f, tri in enumerate(corners):
        cv2.fillConvexPoly(face_id, tri, f + 1, lineType=cv2.LINE_8, shift=4)
    face = face_id - 1
    hit = face >= 0
    xyz = np.full((size, size, 3), np.nan, np.float32)
    ys, xs = np.nonzero(hit)
    tri = template.faces[face[ys, xs]]  # (k, 3)
    uv = template.uv[tri].astype(np.float64)  # (k, 3, 2)
    p = (np.column_stack([xs, ys]) + 0.5) / size
    e1, e2, d = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0], p - uv[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    det = np.where(np.abs(det) < 1e-18, 1e-18, det)
    b1 = (d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]) / det
    b2 = (e1[:, 0] * d[:, 1] - e1[:, 1] * d[:, 0]) / det
    bary = np.clip(np.column_stack([1 - b1 - b2, b1, b2]), 0, 1)
    bary /= bary.sum(1, keepdims=True)
    xyz[ys, xs] = np.einsum("kj,kjc->kc", bary, vertices[tri])
    return xyz, face


def build_views(template: GarmentTemplate, size: int | None = None, smoothing: int = SMOOTHING) -> CanonicalViews:
    """Canonical front and back views of a template at atlas resolution ``size``."""
    size = size or template.atlas_size
    vertices = smoothed_vertices(template, smoothing)
    xyz, face = rasterize_uv(template, size, vertices)
    lo, hi = vertices.min(0), vertices.max(0)
    scale = size / (1024 * METRES_PER_PIXEL)  # coarser than the texels, so every pixel sees both surfaces
    h = int(np.ceil((hi[1] - lo[1]) * scale)) + 2 * MARGIN
    w = int(np.ceil((hi[0] - lo[0]) * scale)) + 2 * MARGIN

    def project(points: np.ndarray) -> np.ndarray:
        return np.stack([(points[..., 0] - lo[0]) * scale + MARGIN, (hi[1] - points[..., 1]) * scale + MARGIN], -1)

    texel_xy = project(xyz).astype(np.float32)
    hit = face >= 0
    v = vertices[template.faces]
    ys, xs = np.nonzero(hit)
    px = np.clip(texel_xy[ys, xs].astype(int), 0, [w - 1, h - 1])
    flat = px[:, 1] * w + px[:, 0]
    z = xyz[ys, xs, 2]
    seen = {}
    for side, sign in (("front", 1.0), ("back", -1.0)):
        nearest = np.full(h * w, -np.inf)
        np.maximum.at(nearest, flat, sign * z)
        # Depth only: wrinkles tilt faces away from the camera without hiding them.
        visible = sign * z >= nearest[flat] - DEPTH_TOLERANCE
        mask = np.zeros((size, size), bool)
        mask[ys[visible], xs[visible]] = True
        seen[side] = mask
    silhouette = np.zeros((h, w), np.uint8)
    tris = np.round((project(v.astype(np.float64)) - 0.5) * 16).astype(np.int32)
    for tri in tris:  # one call per triangle: a single fillPoly would XOR overlaps
        cv2.fillConvexPoly(silhouette, tri, 1, lineType=cv2.LINE_8, shift=4)
    return CanonicalViews(
        garment=template.garment,
        atlas_size=size,
        shape=(h, w),
        texel_xy=texel_xy,
        texel_remap=remap_coordinates(texel_xy),
        seen=seen,
        panel=template.panel_masks(size),
        silhouette=silhouette,
        landmarks=np.where(template.landmark_present[:, None], project(vertices[template.landmark_vertices]), np.nan),
        origin=(float(lo[0]), float(hi[1])),
        pixels_per_metre=float(scale),
    )


def remap_coordinates(xy: np.ndarray) -> np.ndarray:
    """Pixel-centre positions ``(..., 2)`` (NaN = none) as ``cv2.remap`` coordinates
    (pixel-index convention, ``OFF_MESH`` for none), float32."""
    return np.where(np.isnan(xy), OFF_MESH, xy - 0.5).astype(np.float32)


@lru_cache(maxsize=8)
def canonical_views(garment: GarmentType | str, size: int = 1024) -> CanonicalViews:
    """The cached views of a shipped template (about a second to build, once per process)."""
    return build_views(load_template(garment), size)
