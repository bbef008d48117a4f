"""Forward kinematics and linear blend skinning (LBS) in numpy.

Conventions: a skeleton is ``bone_rest (b, 4, 4) float``, the rigid world transform of
every bone in the rest (bind) pose, and ``parents (b,) int`` with ``parents[i] < i`` and
``-1`` for the root. A pose is a rotation per bone, expressed in that bone's rest frame
(the columns of ``bone_rest[i, :3, :3]``), applied at the bone's head.
"""

from collections.abc import Mapping

import numpy as np


def rotation_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (axis times angle in radians).

    Parameters
    ----------
    rotvec : (3,) float

    Returns
    -------
    (3, 3) float
    """
    rotvec = np.asarray(rotvec, dtype=np.float64)
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.eye(3)
    k = rotvec / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * kx + (1.0 - np.cos(angle)) * (kx @ kx)


def world_to_local(bone_rest: np.ndarray, bone: int, rotation: np.ndarray) -> np.ndarray:
    """Express a world-frame rotation ``(3, 3)`` about a bone's head in its rest frame."""
    basis = bone_rest[bone, :3, :3]
    return basis.T @ rotation @ basis


def forward_kinematics(
    bone_rest: np.ndarray,
    parents: np.ndarray,
    local_rotations: np.ndarray,
    root: np.ndarray | None = None,
) -> np.ndarray:
    """Posed world transforms of every bone.

    Parameters
    ----------
    bone_rest : (b, 4, 4) float
    parents : (b,) int
    local_rotations : (b, 3, 3) float
      Rotation of each bone in its rest frame.
    root : (4, 4) float or None
      Extra rigid transform applied to the whole body (world frame).

    Returns
    -------
    (b, 4, 4) float
    """
    count = len(parents)
    posed = np.empty((count, 4, 4))
    rest_inv = np.linalg.inv(bone_rest)
    for i in range(count):
        local = np.eye(4)
        local[:3, :3] = local_rotations[i]
        p = parents[i]
        if p < 0:
            base = bone_rest[i] if root is None else root @ bone_rest[i]
            posed[i] = base @ local
        else:
            if p >= i:
                raise ValueError(f"parents must precede children, bone {i} has parent {p}")
            posed[i] = posed[p] @ (rest_inv[p] @ bone_rest[i]) @ local
    return posed


def skin(
    vertices: np.ndarray,
    joints: np.ndarray,
    weights: np.ndarray,
    bone_rest: np.ndarray,
    bone_posed: np.ndarray,
) -> np.ndarray:
    """Linear blend skinning of rest-pose vertices.

    Parameters
    ----------
    vertices : (n, 3) float
      Rest-pose positions.
    joints : (n, k) int
      Bone index of each influence.
    weights : (n, k) float
      Influence weights, rows summing to one.
    bone_rest, bone_posed : (b, 4, 4) float

    Returns
    -------
    (n, 3) float
    """
    skinning = bone_posed @ np.linalg.inv(bone_rest)  # (b, 4, 4)
    blended = np.einsum("nk,nkij->nij", weights, skinning[joints])  # (n, 4, 4)
    return np.einsum("nij,nj->ni", blended[:, :3, :3], vertices) + blended[:, :3, 3]


def pose_rotations(bone_names: list[str], pose: Mapping[str, np.ndarray]) -> np.ndarray:
    """Per-bone local rotations ``(b, 3, 3)`` from ``{bone_name: rotvec or (3, 3)}``."""
    rotations = np.tile(np.eye(3), (len(bone_names), 1, 1))
    index = {name: i for i, name in enumerate(bone_names)}
    for name, value in pose.items():
        if name not in index:
            raise KeyError(f"unknown bone {name!r}")
        value = np.asarray(value, dtype=np.float64)
        rotations[index[name]] = value if value.shape == (3, 3) else rotation_matrix(value)
    return rotations
