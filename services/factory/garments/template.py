"""Build a garment template: pattern -> mesh -> drape -> skinning -> files on disk.

Steps: draft the pattern from the T-posed default body, mesh it, wrap the panels around the
body, sew and settle them in Blender, let the body move from T-pose to its rest A-pose
while the cloth follows, stitch the seams, transfer skinning weights from the body, then
carry the drape to each body preset and settle it there.
"""

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from api_schemas.garments import LANDMARK_NAMES, Category, GarmentType, flip_name
from services.factory import geometry
from services.factory.garments import draft, pattern, placement
from services.factory.garments.drape import Fabric, Schedule, drape
from services.factory.garments.mesher import PatternMesh, mesh_pattern, pack_uv
from services.factory.npz import save_npz
from services.pipeline.avatar import Avatar

VERSION = 1
ATLAS_SIZE = 1024
SPACING = {Category.top: 0.02, Category.bottom: 0.022}
PRESET_SCHEDULE = Schedule(sew=1, settle=30, morph=0, final=0)
SKIN_MARGIN = 0.006  # clear of the skin, so LBS posing does not sink cloth into it


def stitch(vertices: np.ndarray, mesh: PatternMesh, iterations: int = 40) -> np.ndarray:
    """Close the seams: move sewn pairs to their midpoint, spreading the shift smoothly.

    The shift is diffused over the mesh (Jacobi iterations with the seam vertices held)
    so that the cloth next to a seam follows it instead of shearing.
    """
    pairs = mesh.seam_pairs
    target = vertices.copy()
    # Pairs can chain (a corner sewn to several panels): average over connected groups.
    parent = np.arange(len(vertices))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in pairs:
        parent[find(i)] = find(j)
    roots = np.array([find(i) for i in range(len(vertices))])
    fixed = np.zeros(len(vertices), dtype=bool)
    fixed[pairs.ravel()] = True
    for root in np.unique(roots[fixed]):
        group = np.flatnonzero(roots == root)
        target[group] = vertices[group].mean(axis=0)
    shift = np.where(fixed[:, None], target - vertices, 0.0)
    neighbors = geometry.vertex_neighbors(mesh.faces, len(vertices))
    free = np.flatnonzero(~fixed)
    for _ in range(iterations):
        shift[free] = np.array([shift[neighbors[i]].mean(axis=0) for i in free])
    return vertices + shift


def symmetrize(vertices: np.ndarray, mesh: PatternMesh) -> np.ndarray:
    """Make a drape mirror-symmetric by mirroring its better half onto the other.

    The avatar is symmetric but the cloth solver is not quite, so a sleeve can twist one
    way on one arm only. Of the two halves, the one with more faces within 20% of their
    pattern area is kept; vertices on the centre line (their own mirror image, or sewn to it
    as along the trousers' crotch seams) get x = 0.
    """
    m = mesh.mirror
    centre = m == np.arange(len(m))
    pairs = mesh.seam_pairs[m[mesh.seam_pairs[:, 0]] == mesh.seam_pairs[:, 1]]
    centre[pairs.ravel()] = True
    rest = geometry.face_areas(mesh.points, mesh.faces)
    best, best_score = vertices, -1.0
    for sign in (1.0, -1.0):
        keep = sign * vertices[:, 0] > sign * vertices[m, 0]
        out = vertices.copy()
        out[m[keep]] = vertices[keep] * [-1.0, 1.0, 1.0]
        out[centre, 0] = 0.0
        ratio = geometry.face_areas(out, mesh.faces) / rest
        score = float((np.abs(ratio - 1.0) <= 0.2).mean())
        if score > best_score:
            best, best_score = out, score
    return best


def skin_outside(points: np.ndarray, body: trimesh.Trimesh, margin: float = SKIN_MARGIN) -> np.ndarray:
    """Push points that are inside the body or closer than ``margin`` out along its normal."""
    closest, _, tri = trimesh.proximity.closest_point(body, points)
    normal = body.face_normals[tri]
    depth = np.einsum("ij,ij->i", points - closest, normal)
    out = points.copy()
    close = depth < margin
    out[close] += (margin - depth[close])[:, None] * normal[close]
    return out


def nearest_body_vertices(points: np.ndarray, body: np.ndarray, k: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest body vertices of each point and inverse-distance weights, ``(n, k)``."""
    dist, idx = cKDTree(body).query(points, k=k)
    w = 1.0 / np.maximum(dist, 1e-4)
    return idx, w / w.sum(axis=1, keepdims=True)


def finish(simulated: np.ndarray, mesh: PatternMesh, body: trimesh.Trimesh) -> np.ndarray:
    """Stitch, symmetrize and clear the skin: simulated cloth ``(n, 3)`` to a template drape."""
    return skin_outside(symmetrize(stitch(simulated.astype(np.float64), mesh), mesh), body)


def transfer_weights(
    garment: np.ndarray, faces: np.ndarray, avatar: Avatar, body: np.ndarray, smooth: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    """Skinning weights for garment vertices from the nearest body vertices, smoothed.

    Returns ``joints (n, 4) uint16`` and ``weights (n, 4) float32``.
    """
    bones = len(avatar.bone_names)
    dense = np.zeros((len(body), bones))
    np.add.at(dense, (np.arange(len(body))[:, None], avatar.joints.astype(np.int64)), avatar.weights)
    idx, w = nearest_body_vertices(garment, body)
    g = np.einsum("nk,nkb->nb", w, dense[idx])
    neighbors = geometry.vertex_neighbors(faces, len(garment))
    for _ in range(smooth):
        g = 0.5 * g + 0.5 * np.array([g[nb].mean(axis=0) for nb in neighbors])
    order = np.argsort(-g, axis=1)[:, :4]
    top = np.take_along_axis(g, order, axis=1)
    top /= top.sum(axis=1, keepdims=True)
    return order.astype(np.uint16), top.astype(np.float32)


def carry_to_body(garment: np.ndarray, source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Move garment vertices with the body when it changes shape (same body topology)."""
    idx, w = nearest_body_vertices(garment, source)
    return garment + np.einsum("nk,nkj->nj", w, target[idx] - source[idx])


def drape_quality(
    vertices: np.ndarray, pattern: np.ndarray, faces: np.ndarray, seam_pairs: np.ndarray, body: trimesh.Trimesh
) -> dict[str, float]:
    """Seam gap, share of vertices inside the body and area stretch against the pattern.

    ``vertices (n, 3)`` draped, ``pattern (n, 2)`` flat panel coordinates.
    """
    gaps = geometry.seam_gaps(vertices, seam_pairs)
    inside = geometry.signed_distance(vertices, body) < 0
    ratio = geometry.face_areas(vertices, faces) / geometry.face_areas(pattern, faces)
    return {
        "seam_gap_max_mm": float(gaps.max() * 1000),
        "seam_gap_mean_mm": float(gaps.mean() * 1000),
        "inside_fraction": float(inside.mean()),
        "stretch_within_20pct": float((np.abs(ratio - 1.0) <= 0.2).mean()),
        "stretch_median": float(np.median(ratio)),
    }


def build_template(
    garment: GarmentType, avatar: Avatar, out_dir: Path, log=print, fabric: Fabric | None = None
) -> dict:
    tpose = avatar.named_pose("tpose")
    body_t = avatar.pose_body(tpose)
    bones_t = avatar.posed_bones(tpose)
    body_a = avatar.bodies["default"].vertices.astype(np.float64)
    if garment.category is Category.top:
        measure, draw, place = draft.top_measurements, pattern.top_pattern, placement.place_tshirt
        shrink_edges: tuple[str, ...] = ()
    else:
        measure, draw, place = draft.bottom_measurements, pattern.bottom_pattern, placement.place_trousers
        shrink_edges = ("waist",)  # an elastic waistband holds them up
    # Rounded to 0.01 mm so that template.json holds exactly what the pattern was drawn from.
    m = {k: round(float(v), 5) for k, v in measure(garment, avatar, body_t, bones_t).items()}
    pat = draw(garment, m)
    mesh = mesh_pattern(pat, SPACING[garment.category])
    uv, boxes = pack_uv(mesh)
    body_t_mesh = trimesh.Trimesh(body_t, avatar.faces, process=False)
    start = placement.push_out(place(mesh, avatar, body_t, bones_t), body_t, body_t_mesh.vertex_normals)
    rest = np.hstack([mesh.points, np.zeros((len(mesh.points), 1))])
    shrink = np.zeros(len(mesh.points))
    for (_, edge_name), ids in mesh.edge_vertices.items():
        if edge_name in shrink_edges:
            shrink[ids] = 0.06
    schedule, fabric = Schedule(), fabric or Fabric()
    snaps, seconds = drape(
        np.stack([body_t, body_a]), avatar.faces, start, rest, mesh.faces, mesh.seam_pairs, shrink, schedule, fabric
    )
    body_a_mesh = trimesh.Trimesh(body_a, avatar.faces, process=False)
    quality_args = (mesh.points, mesh.faces, mesh.seam_pairs)
    raw = drape_quality(snaps[-1].astype(np.float64), *quality_args, body_a_mesh)
    log(f"{garment.value}: {len(mesh.points)} vertices, simulated in {seconds:.0f} s, raw {raw}")
    draped = finish(snaps[-1], mesh, body_a_mesh)
    draped_t = finish(snaps[0], mesh, body_t_mesh)
    quality = {"default": drape_quality(draped, *quality_args, body_a_mesh)}
    log(f"  default: {quality['default']}")
    joints, weights = transfer_weights(draped, mesh.faces, avatar, body_a)

    arrays = {
        "vertices": draped.astype(np.float32),
        "vertices_tpose": draped_t.astype(np.float32),
        "faces": mesh.faces.astype(np.int32),
        "uv": uv.astype(np.float32),
        "pattern": mesh.points.astype(np.float32),
        "face_panel": mesh.face_panel.astype(np.uint8),
        "vertex_panel": mesh.vertex_panel.astype(np.uint8),
        "boundary": mesh.boundary,
        "seam_pairs": mesh.seam_pairs.astype(np.int32),
        "mirror": mesh.mirror.astype(np.int32),
        "joints": joints,
        "weights": weights,
    }
    for name, body in avatar.bodies.items():
        if name == "default":
            continue
        target = body.vertices.astype(np.float64)
        carried = carry_to_body(draped, body_a, target)
        snap, sec = drape(
            target[None], avatar.faces, carried, rest, mesh.faces, mesh.seam_pairs, shrink, PRESET_SCHEDULE, fabric
        )
        target_mesh = trimesh.Trimesh(target, avatar.faces, process=False)
        final = finish(snap[-1], mesh, target_mesh)
        quality[name] = drape_quality(final, *quality_args, target_mesh)
        arrays[f"drape.{name}"] = final.astype(np.float32)
        log(f"  {name}: settled in {sec:.0f} s, {quality[name]}")

    names = [p.name for p in pat.panels]
    placed = {lm.name: lm for lm in pat.landmarks}
    landmarks: list[dict] = []
    for name in LANDMARK_NAMES[garment]:  # the category's order; absent where the type has none
        if name not in placed:
            landmarks.append({"name": name, "absent": True, "flip": flip_name(name)})
            continue
        lm = placed[name]
        vid = mesh.corner(lm.panel, lm.edge, lm.at)
        landmarks.append(
            {
                "name": lm.name,
                "vertex": vid,
                "uv": [round(float(c), 6) for c in uv[vid]],
                "panel": lm.panel,
                "flip": flip_name(lm.name),
            }
        )
    panels = []
    for p in pat.panels:
        loop = np.concatenate([mesh.edge_vertices[(p.name, e.name)][:-1] for e in p.edges])
        panels.append(
            {
                "name": p.name,
                "facing": p.facing,
                "uv_box": [round(float(c), 6) for c in boxes[p.name]],
                "uv_polygon": [[round(float(a), 6), round(float(b), 6)] for a, b in uv[loop]],
                "boundary_vertices": loop.tolist(),
                "edges": {e.name: mesh.edge_vertices[(p.name, e.name)].tolist() for e in p.edges},
            }
        )
    meta = {
        "garment": garment.value,
        "category": garment.category.value,
        "version": VERSION,
        "atlas_size": ATLAS_SIZE,
        "coordinates": "glTF: metres, Y up, facing +Z; uv origin top-left, v down",
        "vertex_count": int(len(mesh.points)),
        "face_count": int(len(mesh.faces)),
        "panel_order": names,
        "landmarks": landmarks,
        "panels": panels,
        "seams": [{"a": {"panel": s.a[0], "edge": s.a[1]}, "b": {"panel": s.b[0], "edge": s.b[1]}} for s in pat.seams],
        "measurements": m,
        "drape": {
            "schedule": asdict(schedule),
            "fabric": asdict(fabric),
            "raw_simulation": raw,
            "quality": quality,
        },
        "bodies": list(avatar.bodies),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "template.json").write_text(json.dumps(meta, indent=1) + "\n")
    save_npz(out_dir / "template.npz", arrays)
    return meta
