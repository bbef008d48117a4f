"""Dense-correspondence targets of a synthetic photo, from the generator's UV map.

Every pixel of a target garment shows an atlas texel, whose position on the A-posed drape
(``views.CanonicalViews.metres_of``, in the network's output units) and side (seen from the
front, only from the back, or from neither) the type's template gives. numpy only: training
and the tests that need a true correspondence share it.
"""

from functools import lru_cache

import numpy as np

from api_schemas.garments import GARMENT_CLASS, GarmentType
from services.pipeline.correspondence import COORD_CENTER, COORD_SCALE

TABLE_SIZE = 512  # atlas texels of the target tables (the UV map's precision is finer)
# Target channels: X, Y (output units), front (1 front, 0 back only, -1 seen from neither), valid.
X, Y, FRONT, VALID = range(4)


@lru_cache(maxsize=8)
def texel_table(garment: GarmentType) -> tuple[np.ndarray, np.ndarray]:
    """Per atlas texel of a type: its drape position in output units ``(s, s, 2) float32``
    (NaN off the mesh) and its side ``(s, s) float32`` (1 front, 0 back only, -1 neither)."""
    from services.pipeline.views import canonical_views

    views = canonical_views(garment, TABLE_SIZE)
    metres = views.metres_of(views.texel_xy)
    units = ((metres - COORD_CENTER) / COORD_SCALE).astype(np.float32)
    side = np.where(views.seen["front"], 1.0, np.where(views.seen["back"], 0.0, -1.0)).astype(np.float32)
    return units, side


def dense_targets(sample: dict) -> np.ndarray:
    """``(h, w, 4) float32`` targets of a sample's photo: X, Y, front, valid (channels above).
    Valid are the pixels of a target garment that the segmentation shows as that garment."""
    uv, owner, seg = sample["uv"], sample["uv_garment"], sample["segmentation"]
    out = np.zeros((*seg.shape, 4), np.float32)
    for g in sample["landmarks"]:
        garment = GarmentType(g)
        cls = GARMENT_CLASS[garment]
        ys, xs = np.nonzero((owner == cls) & (seg == cls))
        if len(ys) == 0:
            continue
        units, side = texel_table(garment)
        tx = np.clip((uv[ys, xs, 0] * TABLE_SIZE).astype(int), 0, TABLE_SIZE - 1)
        ty = np.clip((uv[ys, xs, 1] * TABLE_SIZE).astype(int), 0, TABLE_SIZE - 1)
        pos = units[ty, tx]
        ok = np.isfinite(pos).all(1)
        ys, xs = ys[ok], xs[ok]
        out[ys, xs, X : Y + 1] = pos[ok]
        out[ys, xs, FRONT] = side[ty[ok], tx[ok]]
        out[ys, xs, VALID] = 1.0
    return out
