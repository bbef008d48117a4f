"""Garments the service does not digitize, built per sample for the photos' class ``other``.

Real catalogs show skirts, dresses and open jackets; the network must see them to learn
that they are not a top or a bottom. They are built here from the sample's own body and
drapes rather than by cloth simulation (not yet drafted as sewing patterns):

- a skirt is a surface of revolution hung from the waist: at each height it follows the
  convex support of the body's cross-section (hips, then both thighs), eased and flared;
- a dress is one piece in one fabric: a bodice (a top's drape, sleeveless more often than
  not, lengthened when the top is short) cut off under where its skirt starts, at the natural
  waist or higher, and a skirt held out by the bodice's torso there, its top ring tucked in
  under the bodice's lower edge so that no rim or skin shows between them; the generator
  prints both with one pattern (``Generator._dress_textures``);
- an open jacket is a long-sleeve drape pushed out along its normals with its front centre
  cut open.

Every piece is skinned with the weights of the nearest rest-pose body vertex, so it poses
with the body by LBS like the hair and shoes. Coordinates are glTF's (metres, Y up, Z forward).
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from services.factory.geometry import vertex_normals

SKIRT_LENGTHS = {"mini": (0.28, 0.36), "knee": (0.48, 0.58), "midi": (0.66, 0.8)}
DRESS_LENGTHS = {"mini": 0.2, "knee": 0.45, "midi": 0.35}


@dataclass(frozen=True)
class Piece:
    vertices: np.ndarray  # (n, 3) float, rest pose of the sample's body
    faces: np.ndarray  # (m, 3) int
    uv: np.ndarray  # (n, 2) float in [0, 1], for a tiled fabric texture
    joints: np.ndarray  # (n, 4) int
    weights: np.ndarray  # (n, 4) float


def _support(points: np.ndarray, center: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Support function ``(a,)`` of ``points (n, 2)`` (x, z) around ``center`` along ``angles``."""
    d = np.column_stack([np.sin(angles), np.cos(angles)])
    return ((points - center) @ d.T).max(axis=0)


def skirt(
    body: np.ndarray,
    top_y: float,
    length: float,
    flare: float,
    rng: np.random.Generator,
    rings: int = 16,
    around: int = 48,
    tuck: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A skirt surface from ``top_y`` down by ``length`` (metres) around ``body (n, 3)``, the
    rest-pose vertices of the trunk and legs (the rest pose holds the forearms in front of the
    hips: they must not hold the skirt out).

    ``flare`` is the radius gained per metre of length beyond the body; ``tuck`` pulls the top
    ring in by that much (metres), under a dress's bodice, so that no rim shows at the waist.
    Returns vertices ``(rings * (around + 1), 3)``, faces and uv: ``u`` runs once around from the
    back centre (0 and 1, the one seam) through the front centre (0.5), ``v`` is the length in
    metres from the top ring.
    """
    angles = np.linspace(-np.pi, np.pi, around + 1)  # the back centre twice: the uv seam
    heights = top_y - np.linspace(0, length, rings)
    near = body[np.abs(body[:, 1] - top_y) <= max(0.02, np.abs(body[:, 1] - top_y).min() + 0.01)]
    center = near[:, [0, 2]].mean(axis=0)
    radius = np.zeros(around + 1)
    ease = rng.uniform(0.008, 0.02)
    verts = []
    for k, h in enumerate(heights):
        slab = body[np.abs(body[:, 1] - h) < 0.015][:, [0, 2]]
        if len(slab) >= 8:
            radius = np.maximum(radius, _support(slab, center, angles))
        r = radius + ease + (flare * (top_y - h) if k else -tuck)
        verts.append(
            np.column_stack([center[0] + r * np.sin(angles), np.full(around + 1, h), center[1] + r * np.cos(angles)])
        )
    v = np.concatenate(verts)
    n = around + 1
    i, j = np.meshgrid(np.arange(rings - 1), np.arange(around), indexing="ij")
    a, b = i * n + j, i * n + j + 1
    c, d = a + n, b + n
    faces = np.concatenate(
        [np.column_stack([a.ravel(), c.ravel(), b.ravel()]), np.column_stack([b.ravel(), c.ravel(), d.ravel()])]
    )
    uv = np.column_stack([np.tile((angles + np.pi) / (2 * np.pi), rings), np.repeat(heights[0] - heights, n)])
    return v, faces, uv


def bodice(vertices: np.ndarray, faces: np.ndarray, cut_y: float, torso: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A dress's bodice from a top's drape ``vertices (n, 3)``: the faces above ``cut_y`` and
    the vertices in the band ``cut_y ± 3 cm`` that must hold its skirt out, ``(k, 3)``: those of
    the ``torso (n,) bool`` alone (a long sleeve's cuff hangs at the hips in the rest pose)."""
    keep = vertices[faces].mean(axis=1)[:, 1] >= cut_y
    band = vertices[torso & (np.abs(vertices[:, 1] - cut_y) < 0.03)]
    return faces[keep], band


def open_front(vertices: np.ndarray, faces: np.ndarray, half_gap: float) -> np.ndarray:
    """Faces of a top's drape without its front centre strip ``|x| < half_gap`` (an open jacket)."""
    centroid = vertices[faces].mean(axis=1)
    front = centroid[:, 2] > np.median(vertices[:, 2])
    keep = ~(front & (np.abs(centroid[:, 0]) < half_gap) & (centroid[:, 1] < vertices[:, 1].max() - 0.04))
    return faces[keep]


def inflate(vertices: np.ndarray, faces: np.ndarray, offset: float) -> np.ndarray:
    """Vertices pushed out by ``offset`` along their normals."""
    return vertices + offset * vertex_normals(vertices, faces)


def bind(vertices: np.ndarray, body: np.ndarray, joints: np.ndarray, weights: np.ndarray):
    """Skinning ``(joints, weights)`` of each vertex: those of its nearest body vertex."""
    _, idx = cKDTree(body).query(vertices)
    return joints[idx], weights[idx]
