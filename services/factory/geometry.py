"""Mesh and camera maths in numpy: measurements for the asset checks, normals, view matrices."""

import numpy as np
import trimesh

from services.pipeline.gltf import vertex_normals

__all__ = ["face_areas", "look_at", "seam_gaps", "signed_distance", "vertex_neighbors", "vertex_normals"]


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangle areas ``(m,)`` of ``vertices (n, 2|3)``."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.shape[1] == 2:
        v = np.hstack([v, np.zeros((len(v), 1))])
    cross = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    return 0.5 * np.linalg.norm(cross, axis=1)


def signed_distance(points: np.ndarray, body: trimesh.Trimesh) -> np.ndarray:
    """Distance ``(n,)`` of ``points (n, 3)`` to the body surface, negative inside.

    The sign comes from the normal of the nearest triangle, which is reliable for points
    near a closed, smooth surface such as the avatar's skin.
    """
    closest, distance, tri = trimesh.proximity.closest_point(body, points)
    side = np.einsum("ij,ij->i", points - closest, body.face_normals[tri])
    return np.where(side < 0, -distance, distance)


def seam_gaps(vertices: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Distance ``(k,)`` between the two vertices of each sewn pair ``(k, 2)``."""
    return np.linalg.norm(vertices[pairs[:, 0]] - vertices[pairs[:, 1]], axis=1)


def vertex_neighbors(faces: np.ndarray, count: int) -> list[np.ndarray]:
    """Adjacent vertex ids of every vertex, from the triangle edges."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    order = np.argsort(np.concatenate([edges[:, 0], edges[:, 1]]), kind="stable")
    src = np.concatenate([edges[:, 0], edges[:, 1]])[order]
    dst = np.concatenate([edges[:, 1], edges[:, 0]])[order]
    split = np.searchsorted(src, np.arange(count + 1))
    return [dst[split[i] : split[i + 1]] for i in range(count)]


def look_at(eye: np.ndarray, target: np.ndarray, fov_deg: float, aspect: float) -> np.ndarray:
    """Perspective view-projection matrix ``(4, 4)`` (row-major), Y up."""
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 1.0, 0.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = r, u, -f
    view[:3, 3] = -view[:3, :3] @ eye
    near, far = 0.05, 20.0
    t = 1.0 / np.tan(np.radians(fov_deg) / 2)
    proj = np.zeros((4, 4))
    proj[0, 0], proj[1, 1] = t / aspect, t
    proj[2, 2], proj[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    proj[3, 2] = -1.0
    return proj @ view
