"""Build the avatar from the ``anny`` body model (MakeHuman): presets, skeleton, weights.

anny works in metres with Z up and the body facing -Y; everything we write is in glTF
coordinates (Y up, facing +Z, feet on y = 0). ``to_gltf`` is the one place that converts.
"""

import json
from pathlib import Path

import numpy as np

from services.factory.npz import save_npz
from services.pipeline import skinning

# Phenotype values in [0, 1]. In anny gender 0 is male and 1 female, and age interpolates
# newborn, baby, child, young (2/3), old (1): 0.5 would be a teenager. Unset ones stay 0.5.
ADULT = 2.0 / 3.0
PRESETS: dict[str, dict[str, float]] = {
    "default": {"age": ADULT},
    "female_slim": {"gender": 1.0, "age": ADULT, "weight": 0.2, "muscle": 0.4},
    "female_average": {"gender": 1.0, "age": ADULT, "weight": 0.5, "muscle": 0.5},
    "female_heavy": {"gender": 1.0, "age": ADULT, "weight": 0.9, "muscle": 0.5},
    "male_slim": {"gender": 0.0, "age": ADULT, "weight": 0.2, "muscle": 0.5},
    "male_average": {"gender": 0.0, "age": ADULT, "weight": 0.5, "muscle": 0.5},
    "male_heavy": {"gender": 0.0, "age": ADULT, "weight": 0.9, "muscle": 0.6},
}
INFLUENCES = 4
ANNY_TO_GLTF = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def to_gltf(points: np.ndarray) -> np.ndarray:
    """anny (Z up, facing -Y) to glTF (Y up, facing +Z): ``(x, y, z) -> (x, z, -y)``."""
    return points @ ANNY_TO_GLTF.T


def top_influences(joints: np.ndarray, weights: np.ndarray, count: int = INFLUENCES) -> tuple[np.ndarray, np.ndarray]:
    """Keep the ``count`` largest influences per vertex and renormalise.

    Parameters
    ----------
    joints, weights : (n, k)

    Returns
    -------
    joints : (n, count) uint16
    weights : (n, count) float32
    """
    order = np.argsort(-weights, axis=1)[:, :count]
    top_w = np.take_along_axis(weights, order, axis=1)
    top_j = np.take_along_axis(joints, order, axis=1)
    top_j[top_w <= 0] = 0
    top_w = np.clip(top_w, 0.0, None)
    top_w = top_w / top_w.sum(axis=1, keepdims=True)
    return top_j.astype(np.uint16), top_w.astype(np.float32)


def tpose(bone_names: list[str], bone_rest: np.ndarray) -> dict[str, list[float]]:
    """Bone-local rotations that raise both upper arms from the A-pose to horizontal."""
    pose: dict[str, list[float]] = {}
    for side, sign in (("L", 1.0), ("R", -1.0)):
        upper = bone_names.index(f"upperarm01.{side}")
        direction = bone_rest[upper, :3, 1]  # the bone's Y axis runs along it
        angle = np.arctan2(-direction[1], abs(direction[0]))
        world = skinning.rotation_matrix(np.array([0.0, 0.0, sign * angle]))
        local = skinning.world_to_local(bone_rest, upper, world)
        pose[f"upperarm01.{side}"] = _rotvec(local).tolist()
    return pose


def _rotvec(rotation: np.ndarray) -> np.ndarray:
    angle = np.arccos(np.clip((np.trace(rotation) - 1.0) / 2.0, -1.0, 1.0))
    if angle < 1e-9:
        return np.zeros(3)
    axis = np.array(
        [
            rotation[2, 1] - rotation[1, 2],
            rotation[0, 2] - rotation[2, 0],
            rotation[1, 0] - rotation[0, 1],
        ]
    )
    return axis / (2.0 * np.sin(angle)) * angle


def build_avatar(out_dir: Path) -> dict:
    """Evaluate anny for every preset and write ``avatar.json`` and ``avatar.npz``."""
    import anny  # factory-only dependency
    import torch

    model = anny.Anny()
    bone_names = list(model.bone_labels)
    parents = [int(p) for p in model.bone_parents]
    faces = model.get_triangular_faces().numpy().astype(np.int32)
    joints, weights = top_influences(model.vertex_bone_indices.numpy(), model.vertex_bone_weights.numpy())
    arrays: dict[str, np.ndarray] = {"faces": faces, "joints": joints, "weights": weights}
    bodies: dict[str, dict] = {}
    frame = np.eye(4)
    frame[:3, :3] = ANNY_TO_GLTF
    for name, phenotype in PRESETS.items():
        with torch.no_grad():
            out = model(phenotype_kwargs=dict(phenotype))
        vertices = to_gltf(out["rest_vertices"][0].double().numpy())
        bone_rest = frame @ out["rest_bone_poses"][0].double().numpy()
        lift = -vertices[:, 1].min()
        vertices[:, 1] += lift
        bone_rest[:, 1, 3] += lift
        arrays[f"{name}.vertices"] = vertices.astype(np.float32)
        arrays[f"{name}.bone_rest"] = bone_rest
        full = {label: float(phenotype.get(label, 0.5)) for label in model.phenotype_labels}
        bodies[name] = {
            "phenotype": full,
            "height_m": round(float(vertices[:, 1].max()), 4),
        }
    meta = {
        "source": f"anny {anny.__version__}",
        "coordinates": "glTF: metres, Y up, facing +Z, feet on y=0, wearer's left is +X",
        "rest_pose": "A-pose",
        "bone_names": bone_names,
        "parents": parents,
        "bodies": bodies,
        "poses": {"tpose": tpose(bone_names, arrays["default.bone_rest"])},
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "avatar.json").write_text(json.dumps(meta, indent=1) + "\n")
    save_npz(out_dir / "avatar.npz", arrays)
    return meta
