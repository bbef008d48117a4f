"""Body measurements for pattern drafting, read off the avatar mesh.

All in glTF coordinates (metres, Y up, facing +Z, wearer's left +X).
"""

from dataclasses import dataclass

import numpy as np

ARM_BONES = ("clavicle", "shoulder01", "upperarm", "lowerarm", "wrist", "finger", "metacarpal")
HEAD_BONES = ("neck", "head", "eye")


@dataclass(frozen=True)
class Section:
    """Horizontal cross-section of a body part approximated by an ellipse."""

    y: float
    center_x: float
    center_z: float
    half_width: float  # along X
    half_depth: float  # along Z

    @property
    def perimeter(self) -> float:
        return ellipse_perimeter(self.half_width, self.half_depth)


def ellipse_perimeter(a: float, b: float) -> float:
    """Ramanujan's approximation of the perimeter of an ellipse with semi-axes a, b."""
    return float(np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b))))


def dominant_bones(bone_names: list[str], joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Name of the strongest influence of each vertex, ``(n,) str``."""
    best = joints[np.arange(len(joints)), np.argmax(weights, axis=1)]
    return np.asarray(bone_names)[best]


def section(points: np.ndarray, y: float, band: float = 0.01) -> Section:
    """Ellipse fit (bounding box) of ``points (n, 3)`` within ``band`` of height ``y``.

    The band widens (up to 4 cm) where the mesh is coarse.
    """
    s = points[np.abs(points[:, 1] - y) < band]
    while len(s) < 12 and band < 0.04:
        band *= 1.5
        s = points[np.abs(points[:, 1] - y) < band]
    if len(s) < 12:
        raise ValueError(f"too few body vertices ({len(s)}) near y={y:.3f}")
    lo, hi = s.min(axis=0), s.max(axis=0)
    return Section(
        y=y,
        center_x=float((lo[0] + hi[0]) / 2),
        center_z=float((lo[2] + hi[2]) / 2),
        half_width=float((hi[0] - lo[0]) / 2),
        half_depth=float((hi[2] - lo[2]) / 2),
    )


def top_surface(points: np.ndarray, x: float, half_depth: float = 0.1, band: float = 0.008) -> float:
    """Highest point of ``points`` in a thin slab at ``x`` (used for shoulder heights)."""
    s = points[(np.abs(points[:, 0] - x) < band) & (np.abs(points[:, 2]) < half_depth)]
    return float(s[:, 1].max())


def crotch_height(points: np.ndarray, step: float = 0.005) -> float:
    """Height where the legs join: the lowest y with body vertices at |x| < 1 cm."""
    middle = points[(np.abs(points[:, 0]) < 0.01) & (points[:, 1] > 0.3) & (points[:, 1] < 1.2)]
    return float(middle[:, 1].min())


def arm_radius(points: np.ndarray, origin: np.ndarray, axis: np.ndarray, distance: float, band: float = 0.015) -> float:
    """Mean distance to the arm axis of the arm vertices ``distance`` along it."""
    rel = points - origin
    along = rel @ axis
    s = rel[np.abs(along - distance) < band]
    radial = s - np.outer(s @ axis, axis)
    return float(np.linalg.norm(radial, axis=1).mean())
