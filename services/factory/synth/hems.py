"""Trouser lengths cut per sample into the trousers' drape.

The drafted trousers reach the ankle. Real catalogs show ankle-length and cropped trousers
(seven-eighths, capris) as often as full-length ones, and with only full lengths a hem above
the ankle reads as shorts. A cut removes the faces of both legs below a height between the
hem and the crotch; each leg's hem landmarks move to the cut's edge, the outer one to its
side seam (farthest from the body's centre line), the inner one to its inseam (nearest), as a
shop's annotator places them. Coordinates are glTF's (metres, Y up, Z forward, the body's left
at +X), in the drape's rest pose.
"""

import numpy as np

from api_schemas.garments import LANDMARK_NAMES, GarmentType
from services.pipeline.template import GarmentTemplate

# name: (probability, share of the leg from the hem up to the crotch that is cut away). Up to
# 0.35 the leg stays over three times the rise, what a shop's trousers are (a capri's hem at
# mid-calf); shorter is a culotte, which no reference calls trousers or shorts.
TROUSER_LENGTHS = {"full": (0.65, (0.0, 0.0)), "ankle": (0.2, (0.04, 0.15)), "capri": (0.15, (0.15, 0.35))}
HEMS = ("hem_left_outer", "hem_left_inner", "hem_right_inner", "hem_right_outer")


def sample_length(rng: np.random.Generator) -> tuple[str, float]:
    """A trouser length's name and the share of the leg it cuts away."""
    names = list(TROUSER_LENGTHS)
    name = names[int(rng.choice(len(names), p=[TROUSER_LENGTHS[n][0] for n in names]))]
    return name, float(rng.uniform(*TROUSER_LENGTHS[name][1]))


def cut_legs(
    template: GarmentTemplate, garment: GarmentType, vertices: np.ndarray, share: float
) -> tuple[np.ndarray, dict[str, int]]:
    """The faces ``(k, 3) int`` of the trousers whose rest drape is ``vertices (n, 3)`` less
    ``share`` of each leg (hem to crotch), and the hem landmarks that move: name -> a vertex on
    the cut's edge. A share of 0 cuts and moves nothing."""
    if share <= 0:
        return template.faces, {}
    names = LANDMARK_NAMES[garment]
    lm = template.landmark_vertices
    crotch = float(vertices[lm[names.index("crotch")], 1])
    hem = float(vertices[lm[[names.index(n) for n in HEMS]], 1].mean())
    if not hem < crotch:
        raise ValueError(f"{garment.value}: hem at {hem:.3f} m is not below the crotch at {crotch:.3f} m")
    keep = vertices[template.faces].mean(axis=1)[:, 1] >= hem + share * (crotch - hem)
    faces = template.faces[keep]
    edge = np.intersect1d(faces.ravel(), template.faces[~keep].ravel())
    moved = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        leg = edge[np.sign(vertices[edge, 0]) == sign]
        if not len(leg):
            raise ValueError(f"{garment.value}: the cut at share {share:.3f} leaves no {side} hem edge")
        out = vertices[leg, 0] * sign
        moved[f"hem_{side}_outer"] = int(leg[np.argmax(out)])
        moved[f"hem_{side}_inner"] = int(leg[np.argmin(out)])
    return faces, moved
