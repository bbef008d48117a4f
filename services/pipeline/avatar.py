"""The rigged avatar: body meshes of the presets, their skeletons, and posing by LBS.

Coordinates are glTF's: metres, Y up, the body faces +Z, feet on ``y = 0``; the wearer's
left is +X. The files are written by ``services.factory.avatar.body``.
"""

import json
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from services.pipeline import skinning

AVATAR_DIR = Path(__file__).resolve().parents[2] / "models" / "avatars"


@dataclass(frozen=True)
class Body:
    """One body shape of the avatar in its rest (A-) pose."""

    name: str
    phenotype: dict[str, float]
    vertices: np.ndarray  # (n, 3) float32
    bone_rest: np.ndarray  # (b, 4, 4) float64


@dataclass(frozen=True)
class Avatar:
    bone_names: list[str]
    parents: np.ndarray  # (b,) int
    faces: np.ndarray  # (m, 3) int32
    joints: np.ndarray  # (n, 4) uint16
    weights: np.ndarray  # (n, 4) float32
    bodies: dict[str, Body]
    poses: dict[str, dict[str, list[float]]]  # named poses, bone-local rotation vectors

    @cached_property
    def bone_index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.bone_names)}

    def posed_bones(self, pose: Mapping[str, np.ndarray], body: str = "default") -> np.ndarray:
        """World transforms ``(b, 4, 4)`` of the bones of ``body`` in ``pose``."""
        rest = self.bodies[body].bone_rest
        rotations = skinning.pose_rotations(self.bone_names, pose)
        return skinning.forward_kinematics(rest, self.parents, rotations)

    def pose_vertices(
        self,
        vertices: np.ndarray,
        joints: np.ndarray,
        weights: np.ndarray,
        pose: Mapping[str, np.ndarray],
        body: str = "default",
    ) -> np.ndarray:
        """Skin any rest-pose geometry bound to this skeleton, e.g. a garment ``(n, 3)``."""
        posed = self.posed_bones(pose, body)
        rest = self.bodies[body].bone_rest
        return skinning.skin(vertices, joints, weights, rest, posed)

    def pose_body(self, pose: Mapping[str, np.ndarray], body: str = "default") -> np.ndarray:
        """Posed body vertices ``(n, 3)``."""
        return self.pose_vertices(self.bodies[body].vertices, self.joints, self.weights, pose, body)

    def named_pose(self, name: str) -> dict[str, np.ndarray]:
        return {bone: np.asarray(r) for bone, r in self.poses[name].items()}


def load_avatar(directory: Path = AVATAR_DIR) -> Avatar:
    meta = json.loads((directory / "avatar.json").read_text())
    arrays = np.load(directory / "avatar.npz")
    bodies = {
        name: Body(
            name=name,
            phenotype=info["phenotype"],
            vertices=arrays[f"{name}.vertices"],
            bone_rest=arrays[f"{name}.bone_rest"].astype(np.float64),
        )
        for name, info in meta["bodies"].items()
    }
    return Avatar(
        bone_names=meta["bone_names"],
        parents=np.asarray(meta["parents"], dtype=np.int64),
        faces=arrays["faces"],
        joints=arrays["joints"],
        weights=arrays["weights"],
        bodies=bodies,
        poses=meta["poses"],
    )
