"""Camisoles: tank tops cut per sample down to thin straps (generator version 17).

The drafted tank top has straps as wide as the shoulder (4 cm). Real catalogs show camisoles and
strappy tops, whose bodice ends a little above the armpits and hangs from straps one or two
centimetres wide; on real product shots their upper half was called ``other``, as a dress's bodice.
A cut removes, on the front and the back, the faces above the bodice's top edge, except those of
a strap band around the middle of each shoulder. The edge runs straight across the back and
straight or in a shallow V across the front. ``neck_left`` / ``neck_right`` move to the straps'
inner top corners, ``shoulder_*`` to their outer ones and ``neck_front`` to the front edge's
centre, as a shop's annotator places them. Coordinates are glTF's (metres, Y up, Z forward), in
the drape's rest pose.
"""

from dataclasses import dataclass

import numpy as np

from api_schemas.garments import LANDMARK_NAMES, GarmentType
from services.pipeline.template import GarmentTemplate

CAMISOLES = 0.4  # share of tank tops cut as camisoles
EDGE = (0.01, 0.07)  # metres of the bodice's top edge above the armpits
DIP = (0.0, 0.06)  # metres the front edge dips at the centre (0: straight across)
HALF_WIDTH = (0.011, 0.017)  # a strap's half-width in metres (the drape's edges are 1.7 cm)


@dataclass(frozen=True)
class Straps:
    edge: float
    dip: float
    half_width: float

    def to_json(self) -> dict:
        sizes = {"edge": self.edge, "dip": self.dip, "half_width": self.half_width}
        return {"shape": "camisole"} | {k: round(v, 4) for k, v in sizes.items()}


def sample_straps(rng: np.random.Generator) -> Straps | None:
    """A camisole's cut for ``CAMISOLES`` of the tank tops, else None (the drafted straps)."""
    if rng.random() >= CAMISOLES:
        return None
    return Straps(float(rng.uniform(*EDGE)), float(rng.uniform(*DIP)), float(rng.uniform(*HALF_WIDTH)))


def cut(
    template: GarmentTemplate, garment: GarmentType, vertices: np.ndarray, straps: Straps
) -> tuple[np.ndarray, dict[str, int], np.ndarray]:
    """The faces ``(k, 3) int`` of the tank top whose rest drape is ``vertices (n, 3)`` cut to
    ``straps``, the landmarks that move (name -> the vertex on the cut's edge nearest to where
    the cut puts it) and ``(n, 3) float`` shifts that put the edge's vertices on the cut's lines
    (across, or on the straps' sides): without them the edge is the faces' saw teeth."""
    if garment is not GarmentType.tank_top:
        raise ValueError(f"only a tank top is cut to straps, not {garment.value!r}")
    names = LANDMARK_NAMES[garment]
    lm = template.landmark_vertices

    def at(name: str) -> np.ndarray:
        return vertices[lm[names.index(name)]]

    armpit_y = float((at("armpit_left")[1] + at("armpit_right")[1]) / 2)
    armpit_x = float(abs(at("armpit_left")[0] - at("armpit_right")[0]) / 2)
    cx = float(at("neck_front")[0])
    neck_x = float(abs(at("neck_left")[0] - at("neck_right")[0]) / 2)
    shoulder_x = float(abs(at("shoulder_left")[0] - at("shoulder_right")[0]) / 2)
    strap_x = (neck_x + shoulder_x) / 2
    front = template.panel_names.index("front")

    def edge_height(off: np.ndarray, panel: np.ndarray) -> np.ndarray:
        """The bodice's top edge at ``off`` metres from the centre line on ``panel``: the front's dips."""
        dip = np.where(panel == front, straps.dip * np.clip(1 - off / armpit_x, 0, 1), 0.0)
        return armpit_y + straps.edge - dip

    centroid = vertices[template.faces].mean(axis=1)
    off = np.abs(centroid[:, 0] - cx)
    above = centroid[:, 1] > edge_height(off, template.face_panel)
    strap = np.abs(off - strap_x) < straps.half_width
    removed = above & ~strap
    faces = template.faces[~removed]
    edge = np.intersect1d(template.faces[removed].ravel(), faces.ravel())
    shift = np.zeros_like(vertices, dtype=np.float64)
    used = np.unique(faces)
    off_v = vertices[used, 0] - cx
    line = edge_height(np.abs(off_v), template.vertex_panel[used])
    near = np.abs(np.abs(off_v) - strap_x) < straps.half_width + 0.02  # a face's edge from the band
    on_strap = (vertices[used, 1] > line + straps.half_width) & near  # the straps' sides, the neck's too
    clamped = np.clip(np.abs(off_v), strap_x - straps.half_width, strap_x + straps.half_width)
    shift[used[on_strap], 0] = (np.sign(off_v) * clamped - off_v)[on_strap]
    across = ~on_strap & np.isin(used, edge)
    shift[used[across], 1] = (line - vertices[used, 1])[across]
    edge = edge[template.vertex_panel[edge] == front]
    if not len(edge):
        raise ValueError(f"straps {straps} cut nothing from the front")
    kept = np.unique(template.faces[~removed & strap].ravel())
    kept = kept[template.vertex_panel[kept] == front]
    strap_top = float(vertices[kept, 1].max())
    points = {"neck_front": (cx, armpit_y + straps.edge - straps.dip)}
    for side in ("left", "right"):
        sign = np.sign(at(f"shoulder_{side}")[0] - cx)
        points[f"neck_{side}"] = (cx + sign * (strap_x - straps.half_width), strap_top)
        points[f"shoulder_{side}"] = (cx + sign * (strap_x + straps.half_width), strap_top)
    snapped = vertices + shift
    return (
        faces,
        {k: int(edge[np.argmin(np.hypot(snapped[edge, 0] - x, snapped[edge, 1] - y))]) for k, (x, y) in points.items()},
        shift,
    )
