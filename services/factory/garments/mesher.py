"""Triangulate a sewing pattern into one fixed-topology mesh and pack its UV atlas.

The boundary of every panel is sampled at a fixed spacing, with the two edges of each seam
sampled at the same count so that their vertices pair one to one; `triangle` then meshes
each panel without adding points on the boundary (switch ``Y``), so the result is the same
on every rebuild. A panel drawn as the mirror of another gets that panel's mesh mirrored,
and a self-symmetric panel is meshed on one half and mirrored: left and right match exactly.
"""

from dataclasses import dataclass

import numpy as np
import triangle
from scipy.spatial import cKDTree

from services.factory.garments.pattern import Pattern


@dataclass(frozen=True)
class PatternMesh:
    pattern: Pattern
    points: np.ndarray  # (n, 2) float, flat pattern coordinates in metres
    faces: np.ndarray  # (m, 3) int, counter-clockwise in pattern coordinates
    vertex_panel: np.ndarray  # (n,) int
    face_panel: np.ndarray  # (m,) int
    boundary: np.ndarray  # (n,) bool
    edge_vertices: dict[tuple[str, str], np.ndarray]  # (panel, edge) -> vertex ids along it
    seam_pairs: np.ndarray  # (k, 2) int, unique sewn vertex pairs
    mirror: np.ndarray  # (n,) int, the vertex a left-right flip maps each vertex to

    def corner(self, panel: str, edge: str, at: str) -> int:
        ids = self.edge_vertices[(panel, edge)]
        return int(ids[0] if at == "start" else ids[-1])


def resample(points: np.ndarray, count: int) -> np.ndarray:
    """``count`` points evenly spaced by arc length along a polyline ``(k, 2)``."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], count)
    return np.stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])], axis=1)


def edge_counts(pattern: Pattern, spacing: float) -> dict[tuple[str, str], int]:
    """Number of samples of every edge; both edges of a seam get the larger count."""
    counts = {(p.name, e.name): max(2, int(np.ceil(e.length / spacing)) + 1) for p in pattern.panels for e in p.edges}
    for seam in pattern.seams:
        n = max(counts[seam.a], counts[seam.b])
        counts[seam.a] = counts[seam.b] = n
    return counts


def _boundary(panel, counts) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The sampled outline ``(k, 2)`` and the loop indices of every edge."""
    loop, edges = [], {}
    for e in panel.edges:
        samples = resample(e.points, counts[(panel.name, e.name)])
        edges[e.name] = len(loop) + np.arange(len(samples))
        loop.extend(samples[:-1])  # the last point starts the next edge
    n_loop = len(loop)
    return np.asarray(loop), {name: ids % n_loop for name, ids in edges.items()}


def _triangulate(polygon: np.ndarray, max_area: float, min_angle: float) -> tuple[np.ndarray, np.ndarray]:
    """Quality triangulation of a closed polygon ``(k, 2)`` keeping its vertices first."""
    k = len(polygon)
    segments = np.stack([np.arange(k), (np.arange(k) + 1) % k], axis=1)
    result = triangle.triangulate({"vertices": polygon, "segments": segments}, f"pq{min_angle:g}a{max_area:.10f}YQ")
    verts, tris = result["vertices"], result["triangles"].astype(np.int64)
    if not np.allclose(verts[:k], polygon):
        raise RuntimeError("triangle moved a boundary vertex")
    a, b, c = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    signed = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    tris[signed < 0] = tris[signed < 0][:, ::-1]
    return verts, tris


def _mesh_panel(panel, counts, spacing: float, min_angle: float):
    """Triangulate one panel: local vertices, CCW triangles, loop size, edge -> local ids.

    A symmetric panel is meshed on its x >= 0 half, closed by its centre line, and mirrored,
    so that the mesh itself is mirror-symmetric.
    """
    loop, edges = _boundary(panel, counts)
    n_loop = len(loop)
    max_area = spacing**2 * np.sqrt(3.0) / 4.0 * 1.1
    if not panel.symmetric:
        verts, tris = _triangulate(loop, max_area, min_angle)
        return verts, tris, n_loop, edges
    half = n_loop // 2
    mirrored = loop[(n_loop - np.arange(n_loop)) % n_loop] * [-1.0, 1.0]
    if n_loop % 2 or not np.allclose(loop, mirrored, atol=1e-9) or abs(loop[half, 0]) > 1e-9:
        raise ValueError(f"panel {panel.name!r} is not sampled symmetrically about x = 0")
    top, bottom = loop[half, 1], loop[0, 1]
    count = max(2, int(np.ceil((top - bottom) / spacing)) + 1)
    centre = np.stack([np.zeros(count), np.linspace(top, bottom, count)], axis=1)[1:-1]
    verts, tris = _triangulate(np.concatenate([loop[: half + 1], centre]), max_area, min_angle)
    inner = verts[half + 1 + len(centre) :]
    # Full layout: outline, centre line, inner half, mirrored inner half.
    full = np.concatenate([loop, centre, inner, inner * [-1.0, 1.0]])
    to_full = np.concatenate([np.arange(half + 1), n_loop + np.arange(len(centre) + len(inner))])
    mirror = np.concatenate(
        [
            (n_loop - np.arange(half + 1)) % n_loop,
            n_loop + np.arange(len(centre)),
            n_loop + len(centre) + len(inner) + np.arange(len(inner)),
        ]
    )
    faces = np.concatenate([to_full[tris], mirror[tris][:, ::-1]])
    return full, faces, n_loop, edges


def _mirror_mesh(source, panel, counts):
    """The mirror image of a meshed panel, so that left and right pieces match exactly."""
    verts, tris, n_loop, edges = source
    for e in panel.edges:
        if counts[(panel.name, e.name)] != len(edges[e.name]):
            raise ValueError(f"mirrored edge {panel.name}.{e.name} is sampled differently")
    return verts * [-1.0, 1.0], tris[:, ::-1].copy(), n_loop, {n: ids[::-1] for n, ids in edges.items()}


def _mirror_map(pattern: Pattern, points: np.ndarray, vertex_panel: np.ndarray) -> np.ndarray:
    """For every vertex, its mirror image: in the same panel if symmetric, else in the twin."""
    names = [p.name for p in pattern.panels]
    twin = {p.name: p.mirror_of for p in pattern.panels if p.mirror_of}
    twin.update({v: k for k, v in twin.items()})
    mirror = np.empty(len(points), dtype=np.int64)
    for pid, panel in enumerate(pattern.panels):
        other = pid if panel.symmetric else names.index(twin[panel.name])
        mine, theirs = np.flatnonzero(vertex_panel == pid), np.flatnonzero(vertex_panel == other)
        distance, idx = cKDTree(points[theirs]).query(points[mine] * [-1.0, 1.0])
        if distance.max() > 1e-9:
            raise ValueError(f"panel {panel.name!r} has no mirror-image mesh")
        mirror[mine] = theirs[idx]
    return mirror


def mesh_pattern(pattern: Pattern, spacing: float, min_angle: float = 30.0) -> PatternMesh:
    counts = edge_counts(pattern, spacing)
    points, faces, vpanel, fpanel, boundary = [], [], [], [], []
    edge_vertices: dict[tuple[str, str], np.ndarray] = {}
    local = {p.name: _mesh_panel(p, counts, spacing, min_angle) for p in pattern.panels if p.mirror_of is None}
    for p in pattern.panels:
        if p.mirror_of is not None:
            local[p.name] = _mirror_mesh(local[p.mirror_of], p, counts)
    offset = 0
    for pid, panel in enumerate(pattern.panels):
        verts, tris, n_loop, edges = local[panel.name]
        for name, ids in edges.items():
            edge_vertices[(panel.name, name)] = offset + ids
        points.append(verts)
        faces.append(tris + offset)
        vpanel.append(np.full(len(verts), pid))
        fpanel.append(np.full(len(tris), pid))
        boundary.append(np.arange(len(verts)) < n_loop)
        offset += len(verts)
    pairs = set()
    for seam in pattern.seams:
        ia, ib = edge_vertices[seam.a], edge_vertices[seam.b][::-1]
        for i, j in zip(ia, ib, strict=True):
            pairs.add((int(min(i, j)), int(max(i, j))))
    return PatternMesh(
        pattern=pattern,
        points=np.concatenate(points),
        faces=np.concatenate(faces),
        vertex_panel=np.concatenate(vpanel),
        face_panel=np.concatenate(fpanel),
        boundary=np.concatenate(boundary),
        edge_vertices=edge_vertices,
        seam_pairs=np.asarray(sorted(pairs), dtype=np.int64),
        mirror=_mirror_map(pattern, np.concatenate(points), np.concatenate(vpanel)),
    )


def pack_uv(mesh: PatternMesh, margin: float = 12 / 1024) -> tuple[np.ndarray, dict[str, list]]:
    """Pack the panels into the unit square at one common scale (equal texel density).

    Shelf packing in pattern order, scale found by bisection. ``margin`` (UV units) is
    kept between panels and to the atlas border for texture bleeding.

    Returns
    -------
    uv : (n, 2) float
      glTF convention: origin at the atlas' top-left, v downwards.
    boxes : {panel: [u0, v0, u1, v1]}
    """
    names = [p.name for p in mesh.pattern.panels]
    lo = [mesh.points[mesh.vertex_panel == i].min(axis=0) for i in range(len(names))]
    hi = [mesh.points[mesh.vertex_panel == i].max(axis=0) for i in range(len(names))]
    sizes = [top - bottom for bottom, top in zip(lo, hi, strict=True)]

    def layout(scale: float):
        x, y, row_h, pos = margin, margin, 0.0, []
        for w, h in sizes:
            w, h = w * scale, h * scale
            if x + w + margin > 1.0 and x > margin:
                x, y, row_h = margin, y + row_h + margin, 0.0
            pos.append((x, y))
            x, row_h = x + w + margin, max(row_h, h)
        fits = all(px + w * scale + margin <= 1.0 + 1e-12 for (px, _), (w, _) in zip(pos, sizes, strict=True))
        return pos, fits and y + row_h + margin <= 1.0

    low, high = 0.0, 10.0
    for _ in range(60):
        mid = (low + high) / 2
        low, high = (mid, high) if layout(mid)[1] else (low, mid)
    scale = low
    pos, _ = layout(scale)
    uv = np.empty_like(mesh.points)
    boxes = {}
    for i, name in enumerate(names):
        sel = mesh.vertex_panel == i
        p = mesh.points[sel]
        uv[sel, 0] = pos[i][0] + (p[:, 0] - lo[i][0]) * scale
        uv[sel, 1] = pos[i][1] + (hi[i][1] - p[:, 1]) * scale
        boxes[name] = [pos[i][0], pos[i][1], pos[i][0] + sizes[i][0] * scale, pos[i][1] + sizes[i][1] * scale]
    return uv, boxes
