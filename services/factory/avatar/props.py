"""Hair and shoe proxies built from the avatar mesh, skinned with the body; a hanger's hook.

Short hair is the scalp shell of the head, offset outwards; shoulder-length and long hair
add a curtain that hangs from the back and sides of the head down over the shoulders (and,
when long, in front of them, where real hair covers necklines), and often a lock or two in
front of a shoulder onto the chest. Shoes are the feet inflated.
Every proxy is bound to the body's skinning weights, so it poses with the body by LBS.
"""

from dataclasses import dataclass

import numpy as np
import trimesh

from services.factory.avatar.measure import dominant_bones
from services.factory.geometry import vertex_normals
from services.pipeline.avatar import Avatar

HAIR_STYLES = ("short", "shoulder", "long")
# Shoulder-length and long hair that falls in front of a shoulder onto the chest, in locks
# over one side or both: real model photos show it often, and it lies over the neckline.
FRONT_LOCKS = {0: 0.55, 1: 0.3, 2: 0.15}
HAIR_COLORS = (
    (0.02, 0.015, 0.01),
    (0.08, 0.04, 0.02),
    (0.25, 0.12, 0.05),
    (0.55, 0.38, 0.18),
    (0.75, 0.6, 0.35),
    (0.35, 0.08, 0.03),
    (0.5, 0.5, 0.5),
)


@dataclass(frozen=True)
class Prop:
    vertices: np.ndarray  # (n, 3) rest pose on the default body
    faces: np.ndarray  # (m, 3)
    joints: np.ndarray  # (n, 4)
    weights: np.ndarray  # (n, 4)


class PropKit:
    """Hair and shoe proxies of one avatar; selections are made once, shapes per body."""

    def __init__(self, avatar: Avatar) -> None:
        self.avatar = avatar
        body = avatar.bodies["default"].vertices.astype(np.float64)
        self.normals = vertex_normals(body, avatar.faces)
        dom = dominant_bones(avatar.bone_names, avatar.joints, avatar.weights)
        feet = np.array([d.startswith(("foot", "toe")) for d in dom]) & (body[:, 1] < 0.12)
        self.head = avatar.bodies["default"].bone_rest[avatar.bone_index["head"], :3, 3]
        top = body[:, 1].max()
        on_head = np.array([d in ("head", "neck03") for d in dom])
        rel = body - self.head
        # The scalp: head vertices above the brow, and behind the ears lower down.
        scalp = on_head & ((body[:, 1] > top - 0.09) | ((rel[:, 2] < -0.02) & (body[:, 1] > self.head[1] + 0.02)))
        self.feet = self._select(feet)
        self.scalp = self._select(scalp)
        self.top = top

    def _select(self, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        faces = self.avatar.faces[mask[self.avatar.faces].all(axis=1)]
        used = np.unique(faces)
        remap = -np.ones(len(mask), np.int64)
        remap[used] = np.arange(len(used))
        return used, remap[faces]

    def _shell(self, body: np.ndarray, selection, offset: float) -> Prop:
        """The selected body faces pushed out by ``offset`` along the skin normal."""
        used, faces = selection
        a = self.avatar
        return Prop(body[used] + offset * self.normals[used], faces, a.joints[used], a.weights[used])

    def shoes(self, body: np.ndarray) -> Prop:
        return self._shell(body, self.feet, 0.006)

    def hair(self, body: np.ndarray, style: str, rng: np.random.Generator) -> Prop:
        """A hair proxy of ``style`` on ``body (n, 3)`` (rest pose, same topology)."""
        cap = self._shell(body, self.scalp, 0.008 + rng.uniform(0, 0.01))
        if style == "short":
            return cap
        length = {"shoulder": rng.uniform(0.2, 0.28), "long": rng.uniform(0.35, 0.5)}[style]
        shift = body[self.scalp[0]].mean(axis=0) - (self.avatar.bodies["default"].vertices[self.scalp[0]]).mean(axis=0)
        head, top = self.head + shift, self.top + shift[1]  # this body's head
        parts = [cap, _curtain(self.avatar, head, top, length, rng)]
        locks = int(rng.choice(list(FRONT_LOCKS), p=list(FRONT_LOCKS.values())))
        sides = [1.0, -1.0] if locks == 2 else [float(rng.choice([1.0, -1.0]))] * locks
        for side in sides:
            parts.append(_lock(self.avatar, body, head, top, side, length, rng))
        offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
        return Prop(
            np.concatenate([p.vertices for p in parts]),
            np.concatenate([p.faces + o for p, o in zip(parts, offsets, strict=True)]),
            np.concatenate([p.joints for p in parts]),
            np.concatenate([p.weights for p in parts]),
        )


def _curtain(avatar, head, top, length, rng, rings: int = 14, around: int = 40) -> Prop:
    """A hanging sheet of hair around the back and sides of the head, ``(rings, around)``.

    It leaves the face open and flares out as it falls, so long hair lies over the
    shoulders and the neckline at the sides.
    """
    span = np.radians(rng.uniform(220, 270))
    angles = np.pi + np.linspace(-span / 2, span / 2, around)  # centred on the back (-Z)
    start_y = top - 0.07
    heights = start_y - np.linspace(0.0, length, rings)
    radius_head = 0.095
    verts = []
    for k, y in enumerate(heights):
        t = k / (rings - 1)
        # Flares out over the shoulders as it falls; the body below sets the minimum radius.
        r = radius_head + t * 0.1
        ring = np.stack(
            [head[0] + r * np.sin(angles), np.full(around, y), head[2] + 0.01 + 0.8 * r * np.cos(angles)], 1
        )
        verts.append(ring)
    return _hanging_sheet(avatar, verts, 0.7)


def _hanging_sheet(avatar, rows: list[np.ndarray], spine: float) -> Prop:
    """A grid of ``rows`` (each ``(k, 3)``, top first) as triangles, skinned to the head at
    the top row, blending to the upper spine by ``spine`` at the bottom row."""
    verts = np.concatenate(rows)
    grid = np.arange(len(verts)).reshape(len(rows), -1)
    a, b, c, d = grid[:-1, :-1], grid[:-1, 1:], grid[1:, :-1], grid[1:, 1:]
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    joints = np.zeros((len(verts), 4), np.uint16)
    weights = np.zeros((len(verts), 4), np.float32)
    t = np.repeat(np.linspace(0.0, 1.0, len(rows)), grid.shape[1])
    joints[:, 0], joints[:, 1] = avatar.bone_index["head"], avatar.bone_index["spine01"]
    weights[:, 0], weights[:, 1] = 1.0 - spine * t, spine * t
    return Prop(verts, faces, joints, weights)


def _lock(avatar, body, head, top, side: float, length: float, rng, rings: int = 12, across: int = 6) -> Prop:
    """A lock of hair from the ``side`` (+1 the wearer's left) of the head down in front of
    the shoulder onto the chest: a ribbon ``(rings, across)`` beside the head down to the jaw,
    then 1.5-3 cm in front of ``body (n, 3)`` (rest pose), skinned like the curtain."""
    x0 = head[0] + side * rng.uniform(0.085, 0.11)  # beside the head, under the curtain
    x1 = head[0] + side * rng.uniform(0.07, 0.16)  # where it ends on the chest
    width, gap = rng.uniform(0.04, 0.08), rng.uniform(0.015, 0.03)
    jaw = head[1] - 0.04
    heights = top - 0.09 - np.linspace(0.0, length, rings)
    trunk = body[body[:, 1] < jaw]
    verts = []
    for y in heights:
        f = np.clip((jaw - y) / 0.12, 0.0, 1.0)  # 0 beside the head, 1 on the chest
        xc = x0 + (x1 - x0) * f
        xs = xc + np.linspace(-width / 2, width / 2, across)
        near = trunk[(np.abs(trunk[:, 1] - y) < 0.02) & (np.abs(trunk[:, 0] - xc) < width / 2 + 0.02)]
        front = near[:, 2].max() + gap if len(near) else head[2]
        z = head[2] + 0.01 + f * (max(front, head[2]) - head[2] - 0.01)
        verts.append(np.column_stack([xs, np.full(across, y), np.full(across, z)]))
    return _hanging_sheet(avatar, verts, 0.85)  # on the chest: mostly with the spine


HANGER_COLORS = ((0.35, 0.2, 0.09), (0.02, 0.02, 0.02), (0.6, 0.6, 0.62), (0.85, 0.85, 0.82))


def hanger(neck: np.ndarray, rng: np.random.Generator, sides: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The hook of a clothes hanger rising from ``neck (3,)`` (the top of a garment's collar,
    metres): a stem and a curl, as a tube ``(vertices, faces)``; the bar hides in the garment."""
    return tube(_hook(neck, rng), rng.uniform(0.002, 0.004), sides)


def clip_hanger(left: np.ndarray, right: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A trouser hanger over a waistband whose two top corners are ``left, right (3,)`` (metres): a
    bar a few centimetres above it, a clip from the bar onto each corner and the hook above the
    bar's middle, as tubes ``(vertices, faces)``."""
    wire, clip = rng.uniform(0.003, 0.005), rng.uniform(0.006, 0.01)
    lift = rng.uniform(0.025, 0.06)
    inset = (right - left) * rng.uniform(0.04, 0.12)
    a, b = left + inset + [0.0, lift, 0.0], right - inset + [0.0, lift, 0.0]
    bar = np.linspace(a - (b - a) * 0.08, b + (b - a) * 0.08, 8)  # a little past the clips
    parts = [tube(bar, wire), tube(_hook((a + b) / 2, rng), wire)]
    parts += [tube(np.linspace(top, top - [0.0, lift + 0.015, 0.0], 4), clip, 6) for top in (a, b)]
    vertices, faces = trimesh.util.append_faces([v for v, _ in parts], [f for _, f in parts])
    return vertices, faces


def _hook(base: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The path ``(n, 3)`` of a hanger's hook: a stem up from ``base (3,)``, then a curl."""
    height, radius = rng.uniform(0.04, 0.07), rng.uniform(0.018, 0.03)
    stem = [base + [0.0, t, 0.0] for t in np.linspace(-0.02, height, 6)]
    top = base + [radius, height, 0.0]
    curl = [top + radius * np.array([-np.cos(a), np.sin(a), 0.0]) for a in np.linspace(0.0, 1.3 * np.pi, 14)[1:]]
    return np.array(stem + curl)


def tube(path: np.ndarray, radius: float, sides: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """A tube of ``radius`` (metres) along ``path (n, 3)``, open at its ends: ``(vertices, faces)``."""
    tangent = np.gradient(path, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    side = np.cross(tangent, [0.0, 0.0, 1.0])
    flat = np.linalg.norm(side, axis=1) < 1e-6  # a path along the view axis
    side[flat] = [1.0, 0.0, 0.0]
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    up = np.cross(side, tangent)
    angles = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    ring = np.cos(angles)[None, :, None] * side[:, None] + np.sin(angles)[None, :, None] * up[:, None]
    vertices = (path[:, None] + radius * ring).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(len(path) - 1), np.arange(sides), indexing="ij")
    a, b = i * sides + j, i * sides + (j + 1) % sides
    faces = np.concatenate(
        [
            np.column_stack([a.ravel(), b.ravel(), a.ravel() + sides]),
            np.column_stack([b.ravel(), b.ravel() + sides, a.ravel() + sides]),
        ]
    )
    return vertices, faces
