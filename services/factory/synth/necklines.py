"""Necklines cut per sample into a top's drape.

Every drafted top has one neckline (a crew neck; a tank top's is scooped). Real catalog tops
show scoop and V necks down to the chest, and with only the crew neck the network learned that
the skin under any neckline is the top: on real photos the neck and chest opening was the
largest share of the pixels called garment that are skin. A cut removes the front panel's
faces inside a U or a V below the template's front neck point; the sides of the neckline
(``neck_left``, ``neck_right``) stay unless the opening is wider than the neck, and
``neck_front`` moves down to the cut's lowest point, as a shop's annotator places them.
Coordinates are glTF's (metres, Y up, Z forward), in the drape's rest pose.
"""

from dataclasses import dataclass

import numpy as np

from api_schemas.garments import LANDMARK_NAMES, GarmentType
from services.pipeline.template import GarmentTemplate

# shape: (probability, extra depth below the template's front neck point in metres)
NECKLINES = {"crew": (0.35, (0.0, 0.0)), "scoop": (0.4, (0.04, 0.16)), "v": (0.25, (0.06, 0.2))}
# The opening's half-width at the neck's sides, of the neck's half-width: past 1 the opening
# reaches out along the shoulders (a wide scoop, a boat neck) and the sides move with it.
WIDTH = (0.8, 1.35)


@dataclass(frozen=True)
class Neckline:
    shape: str  # a key of NECKLINES
    depth: float  # metres below the template's front neck point
    width: float  # share of the neck's half-width

    def to_json(self) -> dict:
        return {"shape": self.shape, "depth": round(self.depth, 4), "width": round(self.width, 3)}


def sample_neckline(rng: np.random.Generator) -> Neckline:
    names = list(NECKLINES)
    shape = names[int(rng.choice(len(names), p=[NECKLINES[n][0] for n in names]))]
    return Neckline(shape, float(rng.uniform(*NECKLINES[shape][1])), float(rng.uniform(*WIDTH)))


def cut(
    template: GarmentTemplate, garment: GarmentType, vertices: np.ndarray, neckline: Neckline
) -> tuple[np.ndarray, dict[str, int]]:
    """The faces ``(k, 3) int`` of the top whose rest drape is ``vertices (n, 3)`` less the
    opening of ``neckline``, and the neck landmarks that move: name -> the vertex on the
    opening's edge nearest to where the opening puts it. A crew neck moves none."""
    names = LANDMARK_NAMES[garment]
    lm = template.landmark_vertices
    front_neck = int(lm[names.index("neck_front")])
    if neckline.shape == "crew" or neckline.depth <= 0:
        return template.faces, {}
    left, right = vertices[lm[names.index("neck_left")]], vertices[lm[names.index("neck_right")]]
    cx = float(vertices[front_neck, 0])
    top = float(min(left[1], right[1]))  # the neck's sides
    bottom = float(vertices[front_neck, 1]) - neckline.depth
    half = neckline.width * abs(float(left[0] - right[0])) / 2
    front_panel = template.panel_names.index("front")
    centroid = vertices[template.faces].mean(axis=1)
    t = np.clip((centroid[:, 1] - bottom) / max(top - bottom, 1e-6), 0.0, 1.0)  # 0 at the bottom, 1 at the sides
    reach = half * (t if neckline.shape == "v" else np.sqrt(1.0 - (1.0 - t) ** 2))
    opening = (template.face_panel == front_panel) & (centroid[:, 1] > bottom) & (np.abs(centroid[:, 0] - cx) < reach)
    faces = template.faces[~opening]
    edge = np.intersect1d(template.faces[opening].ravel(), faces.ravel())
    edge = edge[template.vertex_panel[edge] == front_panel]
    if not len(edge):  # the opening fell between vertices: nothing was cut
        return template.faces, {}
    points = {"neck_front": (cx, bottom)}
    if neckline.width > 1:
        points |= {
            "neck_left": (cx + np.sign(left[0] - cx) * half, top),
            "neck_right": (cx - np.sign(left[0] - cx) * half, top),
        }
    return faces, {
        k: int(edge[np.argmin(np.hypot(vertices[edge, 0] - x, vertices[edge, 1] - y))]) for k, (x, y) in points.items()
    }
