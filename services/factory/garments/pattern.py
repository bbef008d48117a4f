"""Parametric sewing patterns of the tops and bottoms, drafted from body measurements.

A panel is a closed outline of named edges, listed counter-clockwise as seen from the
outside of the garment, in pattern coordinates (metres; x to the right, y up). Front
panels are drawn as seen from the front (x = world +X, the wearer's left), back panels as
seen from behind (x = world -X). Because every panel runs counter-clockwise seen from
outside, the two edges of a seam always run in opposite directions.
"""

from dataclasses import dataclass, field

import numpy as np

from api_schemas.garments import GarmentType


@dataclass(frozen=True)
class Edge:
    name: str
    points: np.ndarray  # (k, 2) float, k >= 2: a polyline from its start to its end corner

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())


@dataclass(frozen=True)
class Panel:
    name: str
    facing: str  # "front" | "back"
    edges: tuple[Edge, ...]
    mirror_of: str | None = None  # meshed as the mirror image of this panel
    symmetric: bool = False  # mirror-symmetric about x = 0, outline starting on that line

    def edge(self, name: str) -> Edge:
        for e in self.edges:
            if e.name == name:
                return e
        raise KeyError(f"panel {self.name!r} has no edge {name!r}")

    def extent(self, y: float) -> tuple[float, float]:
        """Smallest and largest x of the outline at height ``y`` (clamped to the outline)."""
        pts = np.concatenate([e.points for e in self.edges])
        y = float(np.clip(y, pts[:, 1].min() + 1e-9, pts[:, 1].max() - 1e-9))
        xs = []
        for e in self.edges:
            p = e.points
            for a, b in zip(p[:-1], p[1:], strict=True):
                if (a[1] - y) * (b[1] - y) <= 0 and a[1] != b[1]:
                    t = (y - a[1]) / (b[1] - a[1])
                    xs.append(a[0] + t * (b[0] - a[0]))
        if not xs:  # y on a horizontal edge
            near = pts[np.abs(pts[:, 1] - y) < 1e-6]
            xs = list(near[:, 0])
        return float(min(xs)), float(max(xs))


@dataclass(frozen=True)
class Seam:
    a: tuple[str, str]  # (panel, edge)
    b: tuple[str, str]


@dataclass(frozen=True)
class Landmark:
    name: str
    panel: str
    edge: str
    at: str  # "start" | "end": which corner of the edge


@dataclass(frozen=True)
class Pattern:
    garment: GarmentType
    panels: tuple[Panel, ...]
    seams: tuple[Seam, ...]
    landmarks: tuple[Landmark, ...]
    measurements: dict[str, float] = field(default_factory=dict)

    def panel(self, name: str) -> Panel:
        for p in self.panels:
            if p.name == name:
                return p
        raise KeyError(f"no panel {name!r}")


def line(*points: tuple[float, float]) -> np.ndarray:
    return np.asarray(points, dtype=np.float64)


def bezier(p0, p1, p2, p3, count: int = 24) -> np.ndarray:
    """Cubic Bezier curve sampled at ``count`` points, ``(count, 2)``."""
    t = np.linspace(0.0, 1.0, count)[:, None]
    p0, p1, p2, p3 = (np.asarray(p, dtype=np.float64) for p in (p0, p1, p2, p3))
    return (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3


def mirror_panel(panel: Panel, name: str, facing: str) -> Panel:
    """Mirror ``x -> -x``; edge order and directions are reversed to stay counter-clockwise.

    Edge names are kept: mirroring a left piece gives the right one with the same edges.
    """
    edges = tuple(Edge(e.name, (e.points * [-1.0, 1.0])[::-1].copy()) for e in reversed(panel.edges))
    return Panel(name, facing, edges, mirror_of=panel.name)


# --- T-shirt ------------------------------------------------------------------------------


def _torso_panel(name: str, facing: str, m: dict[str, float], neck_drop: float, plus_side: str) -> Panel:
    """Front or back T-shirt body; ``plus_side`` is the wearer's side at pattern +x."""
    s, o = plus_side, ("r" if plus_side == "l" else "l")
    W, Wh, sw, nw = m["chest_half"], m["hem_half"], m["shoulder_x"], m["neck_x"]
    ya, yh, ysh, yns = m["armpit_y"], m["hem_y"], m["shoulder_y"], m["neck_y"]
    ynf = yns - neck_drop

    def armhole(sign: float) -> np.ndarray:
        return bezier(
            (sign * W, ya),
            (sign * (sw + 0.45 * (W - sw)), ya),
            (sign * sw, ya + 0.35 * (ysh - ya)),
            (sign * sw, ysh),
            count=20,
        )

    t = np.linspace(0.0, np.pi / 2, 16)
    neck_half = np.stack([nw * np.cos(t), yns - neck_drop * np.sin(t)], axis=1)
    edges = (
        Edge(f"hem_{s}", line((0.0, yh), (Wh, yh))),
        Edge(f"side_{s}", line((Wh, yh), (W, ya))),
        Edge(f"armhole_{s}", armhole(1.0)),
        Edge(f"shoulder_{s}", line((sw, ysh), (nw, yns))),
        Edge(f"neck_{s}", neck_half),
        Edge(f"neck_{o}", (neck_half * [-1.0, 1.0])[::-1].copy()),
        Edge(f"shoulder_{o}", line((-nw, yns), (-sw, ysh))),
        Edge(f"armhole_{o}", armhole(-1.0)[::-1].copy()),
        Edge(f"side_{o}", line((-W, ya), (-Wh, yh))),
        Edge(f"hem_{o}", line((-Wh, yh), (0.0, yh))),
    )
    assert abs(ynf - neck_half[-1, 1]) < 1e-9
    return Panel(name, facing, edges, symmetric=True)


def _sleeve_panel(name: str, m: dict[str, float], plus: str) -> Panel:
    """Sleeve with the cuff at y = 0 and the cap on top; ``plus`` is the facing at +x."""
    S, Sc, L, hc = m["sleeve_width"], m["cuff_width"], m["sleeve_length"], m["cap_height"]
    o = "back" if plus == "front" else "front"
    cap = bezier((S / 2, L), (S / 4, L + hc * 0.9), (S / 8, L + hc), (0.0, L + hc), count=16)
    return Panel(
        name,
        "front",
        (
            Edge(f"cuff_{plus}", line((0.0, 0.0), (Sc / 2, 0.0))),
            Edge(f"under_{plus}", line((Sc / 2, 0.0), (S / 2, L))),
            Edge(f"cap_{plus}", cap),
            Edge(f"cap_{o}", (cap * [-1.0, 1.0])[::-1].copy()),
            Edge(f"under_{o}", line((-S / 2, L), (-Sc / 2, 0.0))),
            Edge(f"cuff_{o}", line((-Sc / 2, 0.0), (0.0, 0.0))),
        ),
    )


def top_pattern(garment: GarmentType, m: dict[str, float]) -> Pattern:
    """A T-shirt or long sleeve (front, back, two sleeves; the measurements set the sleeve's
    length and cuff) or a tank top (front and back only: its armholes are open edges, so it
    has no cuff landmarks)."""
    front = _torso_panel("front", "front", m, m["front_neck_drop"], plus_side="l")
    back = _torso_panel("back", "back", m, m["back_neck_drop"], plus_side="r")
    seams = [
        Seam((a, f"{edge}_{s}"), (b, f"{edge}_{s}"))
        for s in ("l", "r")
        for edge, a, b in (("shoulder", "front", "back"), ("side", "front", "back"))
    ]
    landmarks = [
        Landmark("neck_left", "front", "shoulder_l", "end"),
        Landmark("neck_front", "front", "neck_l", "end"),
        Landmark("neck_right", "front", "shoulder_r", "start"),
        Landmark("shoulder_left", "front", "shoulder_l", "start"),
        Landmark("armpit_left", "front", "side_l", "end"),
        Landmark("hem_left", "front", "hem_l", "end"),
        Landmark("hem_center", "front", "hem_l", "start"),
        Landmark("hem_right", "front", "hem_r", "start"),
        Landmark("armpit_right", "front", "side_r", "start"),
        Landmark("shoulder_right", "front", "shoulder_r", "end"),
    ]
    if garment is GarmentType.tank_top:
        return Pattern(garment, (front, back), tuple(seams), tuple(landmarks), dict(m))
    # Seen from outside with the cap up, the left sleeve has the back at +x, the right the front.
    sleeve_l = _sleeve_panel("sleeve_l", m, plus="back")
    sleeve_r = mirror_panel(sleeve_l, "sleeve_r", "front")
    for s in ("l", "r"):
        seams += [
            Seam(("front", f"armhole_{s}"), (f"sleeve_{s}", "cap_front")),
            Seam(("back", f"armhole_{s}"), (f"sleeve_{s}", "cap_back")),
            Seam((f"sleeve_{s}", "under_front"), (f"sleeve_{s}", "under_back")),
        ]
    landmarks += [
        Landmark("cuff_left_outer", "sleeve_l", "cuff_back", "start"),
        Landmark("cuff_left_inner", "sleeve_l", "cuff_front", "start"),
        Landmark("cuff_right_inner", "sleeve_r", "cuff_front", "end"),
        Landmark("cuff_right_outer", "sleeve_r", "cuff_front", "start"),
    ]
    return Pattern(garment, (front, back, sleeve_l, sleeve_r), tuple(seams), tuple(landmarks), dict(m))


# --- Trousers -----------------------------------------------------------------------------


def _trouser_half(name: str, facing: str, m: dict[str, float], kind: str) -> Panel:
    """One leg's front or back, outseam at +x, centre seam near x = 0, crotch towards -x."""
    ww, wh = m[f"{kind}_waist_half"], m[f"{kind}_hip_half"]
    ext, thigh, hem = m[f"{kind}_crotch_ext"], m[f"{kind}_thigh"], m[f"{kind}_hem"]
    yw = m["waist_y"] + (m["back_rise"] if kind == "back" else 0.0)
    yhip, ycr, yhem, yknee = m["hip_y"], m["crotch_y"], m["hem_y"], m["knee_y"]
    yseat = m["seat_y"]
    center = (wh - ext) / 2.0  # the crease line, mid-leg at crotch height
    knee = m[f"{kind}_knee"]
    out_cr = center + thigh / 2
    outseam = np.concatenate(
        [
            line((center + hem / 2, yhem), (center + knee / 2, yknee)),
            bezier(
                (center + knee / 2, yknee),
                (out_cr, ycr - 0.1),
                (wh, yhip - 0.12),
                (wh, yhip),
                count=14,
            )[1:],
            bezier((wh, yhip), (wh, yhip + 0.04), (ww, yw - 0.04), (ww, yw), count=8)[1:],
        ]
    )
    cx = m[f"{kind}_center_x"]  # the centre seam leans: back panels are set off at the waist
    crotch = np.concatenate(
        [
            line((cx, yw), (0.0, yseat)),
            bezier((0.0, yseat), (0.0, ycr + 0.03), (-ext * 0.5, ycr), (-ext, ycr), count=12)[1:],
        ]
    )
    inseam = np.concatenate(
        [
            bezier(
                (-ext, ycr),
                (center - thigh / 2, ycr - 0.05),
                (center - knee / 2, yknee + 0.1),
                (center - knee / 2, yknee),
                count=14,
            ),
            line((center - knee / 2, yknee), (center - hem / 2, yhem))[1:],
        ]
    )
    return Panel(
        name,
        facing,
        (
            Edge("hem", line((center - hem / 2, yhem), (center + hem / 2, yhem))),
            Edge("outseam", outseam),
            Edge("waist", line((ww, yw), (cx, yw))),
            Edge("crotch", crotch),
            Edge("inseam", inseam),
        ),
    )


def bottom_pattern(garment: GarmentType, m: dict[str, float]) -> Pattern:
    """Trousers or shorts: front and back of each leg (the measurements set the hem)."""
    front_l = _trouser_half("front_l", "front", m, "front")
    back_r = _trouser_half("back_r", "back", m, "back")
    front_r = mirror_panel(front_l, "front_r", "front")
    back_l = mirror_panel(back_r, "back_l", "back")
    seams = []
    for s in ("l", "r"):
        seams += [
            Seam((f"front_{s}", "outseam"), (f"back_{s}", "outseam")),
            Seam((f"front_{s}", "inseam"), (f"back_{s}", "inseam")),
        ]
    seams += [
        Seam(("front_l", "crotch"), ("front_r", "crotch")),
        Seam(("back_l", "crotch"), ("back_r", "crotch")),
    ]
    landmarks = (
        Landmark("waist_left", "front_l", "waist", "start"),
        Landmark("waist_center", "front_l", "waist", "end"),
        Landmark("waist_right", "front_r", "waist", "end"),
        Landmark("crotch", "front_l", "crotch", "end"),
        Landmark("hem_left_outer", "front_l", "hem", "end"),
        Landmark("hem_left_inner", "front_l", "hem", "start"),
        Landmark("hem_right_inner", "front_r", "hem", "end"),
        Landmark("hem_right_outer", "front_r", "hem", "start"),
    )
    return Pattern(garment, (front_l, front_r, back_l, back_r), tuple(seams), landmarks, dict(m))
