"""Triangulate a sewing pattern into one fixed-topology mesh and pack its UV atlas.

The boundary of every panel is sampled at a fixed spacing, with the two edges of each seam
sampled at the same count so that their vertices pair one to one; `triangle` then meshes
each panel without adding points on the boundary (switch ``Y``), so the result is the same
on every rebuild.
"""

from dataclasses import dataclass

import numpy as np
import triangle

from services.factory.pattern import Pattern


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
    counts = {
        (p.name, e.name): max(2, int(np.ceil(e.length / spacing)) + 1)
        for p in pattern.panels
        for e in p.edges
    }
    for seam in pattern.seams:
        n = max(counts[seam.a], counts[seam.b])
        counts[seam.a] = counts[seam.b] = n
    return counts


def mesh_pattern(pattern: Pattern, spacing: float, min_angle: float = 30.0) -> PatternMesh:
    counts = edge_counts(pattern, spacing)
    max_area = spacing**2 * np.sqrt(3.0) / 4.0 * 1.1
    points, faces, vpanel, fpanel, boundary = [], [], [], [], []
    edge_vertices: dict[tuple[str, str], np.ndarray] = {}
    offset = 0
    for pid, panel in enumerate(pattern.panels):
        loop, spans = [], []
        for e in panel.edges:
            samples = resample(e.points, counts[(panel.name, e.name)])
            spans.append((e.name, len(loop), len(samples)))
            loop.extend(samples[:-1])  # the last point starts the next edge
        loop = np.asarray(loop)
        n_loop = len(loop)
        for name, start, n in spans:
            ids = (start + np.arange(n)) % n_loop
            edge_vertices[(panel.name, name)] = offset + ids
        segments = np.stack([np.arange(n_loop), (np.arange(n_loop) + 1) % n_loop], axis=1)
        result = triangle.triangulate(
            {"vertices": loop, "segments": segments}, f"pq{min_angle:g}a{max_area:.10f}YQ"
        )
        verts, tris = result["vertices"], result["triangles"].astype(np.int64)
        if not np.allclose(verts[:n_loop], loop):
            raise RuntimeError(f"triangle moved the boundary of panel {panel.name!r}")
        a, b, c = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
        signed = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        tris[signed < 0] = tris[signed < 0][:, ::-1]
        points.append(verts)
        faces.append(tris + offset)
        vpanel.append(np.full(len(verts), pid))
        fpanel.append(np.full(len(tris), pid))
        boundary.append(np.arange(len(verts)) < n_loop)
        offset += len(verts)
    pairs = set()
    for seam in pattern.seams:
        ia, ib = edge_vertices[seam.a], edge_vertices[seam.b][::-1]
        for i, j in zip(ia, ib):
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
    sizes = [h - l for l, h in zip(lo, hi)]

    def layout(scale: float):
        x, y, row_h, pos = margin, margin, 0.0, []
        for w, h in sizes:
            w, h = w * scale, h * scale
            if x + w + margin > 1.0 and x > margin:
                x, y, row_h = margin, y + row_h + margin, 0.0
            pos.append((x, y))
            x, row_h = x + w + margin, max(row_h, h)
        fits = all(px + w * scale + margin <= 1.0 + 1e-12 for (px, _), (w, _) in zip(pos, sizes))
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
