"""Catalog poses: a documented distribution over the avatar's joint rotations.

A pose is drawn in two steps. First a mode, with probabilities ``MODES``: arms relaxed down
(out from the body or hanging against it), hands meeting in front of the hips, hands on hips,
one hand in a pocket, one hand at the hem, arms crossed, one arm raised to the hair. Then
continuous jitter on every joint used: uniform within the ranges below, all angles in radians
about world axes at the bone's head (glTF: X the wearer's left, Y up, Z forward; a positive Z
rotation raises the left arm, a negative X rotation swings a limb forward). In the rest A-pose
the forearms already point forward and down (elbows bent about 45 degrees), so a positive X
rotation of a forearm straightens it. Torso twist (up to ±0.52 rad = ±30° over three spine
bones), head turn, weight shift onto one leg and a slight knee bend are added to every mode.
Left and right are mirrored with equal probability, and the angles are clamped to joint limits.
"""

import numpy as np

from services.pipeline import skinning
from services.pipeline.avatar import Avatar

# hands_in_front (version 13): real long sleeves whose hands meet before the hips (clasped, in a
# front pocket, holding a bag) had their cuffs placed out beside the body, where no sleeve was.
MODES = {
    "arms_down": 0.3,
    "hands_in_front": 0.12,
    "hands_on_hips": 0.13,
    "hand_in_pocket": 0.15,
    "hand_at_hem": 0.1,
    "arms_crossed": 0.12,
    "hand_to_hair": 0.08,
}
# Upper arms lowered from the rest A-pose (41.6° from vertical) by up to this: real catalog arms
# mostly hang beside the body, and without them a real long sleeve read as a bare forearm
# (generator version 8).
ARMS_DOWN_MAX = 0.62
LIMITS = {"upperarm": 2.6, "lowerarm": 2.4, "spine": 0.25, "neck": 0.45, "upperleg": 0.35, "lowerleg": 0.5}


def _arm(rng, mode: str) -> dict:
    """World-axis rotation vectors (x, y, z) for one left arm: upper arm and forearm.

    A list of rotation vectors is applied in order (first one first)."""
    u = rng.uniform
    if mode == "arms_down":  # from a little out to hanging against the body (6° from vertical)
        return {
            "upperarm01": np.array([u(-0.25, 0.1), 0.0, -u(0.1, ARMS_DOWN_MAX)]),
            "lowerarm01": np.array([u(-0.1, 0.6), 0.0, 0.0]),
        }
    if mode == "hands_on_hips":
        return {
            "upperarm01": np.array([u(-0.1, 0.2), 0.0, -u(0.05, 0.25)]),
            "lowerarm01": np.array([u(-0.2, 0.1), 0.0, -u(1.0, 1.35)]),
        }
    if mode == "hand_in_pocket":
        return {
            "upperarm01": np.array([u(-0.1, 0.1), 0.0, -u(0.25, 0.4)]),
            "lowerarm01": np.array([u(0.2, 0.6), 0.0, -u(0.2, 0.45)]),
        }
    if mode == "hand_at_hem":
        return {
            "upperarm01": np.array([-u(0.1, 0.3), 0.0, -u(0.25, 0.4)]),
            "lowerarm01": np.array([u(-0.2, 0.2), 0.0, -u(0.3, 0.6)]),
        }
    if mode == "arms_crossed":  # forearms bent forward, then turned in across the body
        return {
            "upperarm01": np.array([-u(0.3, 0.5), 0.0, -u(0.2, 0.35)]),
            "lowerarm01": [np.array([-u(0.3, 0.6), 0.0, 0.0]), np.array([0.0, -u(0.9, 1.3), 0.0])],
        }
    if mode == "hands_in_front":  # upper arms hanging, forearms turned in: hands meet before the hips
        return {
            "upperarm01": np.array([-u(0.0, 0.25), 0.0, -u(0.4, ARMS_DOWN_MAX)]),
            "lowerarm01": [np.array([u(-0.1, 0.35), 0.0, 0.0]), np.array([0.0, -u(0.7, 1.1), 0.0])],
        }
    if mode == "hand_to_hair":
        return {
            "upperarm01": np.array([-u(0.1, 0.4), 0.0, u(1.2, 1.6)]),
            "lowerarm01": np.array([-u(0.0, 0.3), 0.0, u(1.8, 2.4)]),
        }
    raise ValueError(f"unknown pose mode {mode!r}")


def _mirror(rotvec: np.ndarray) -> np.ndarray:
    """The same rotation for the other side (mirror in the YZ plane): (x, y, z) -> (x, -y, -z)."""
    return rotvec * [1.0, -1.0, -1.0]


def sample_pose(rng: np.random.Generator, avatar: Avatar) -> tuple[str, dict[str, np.ndarray]]:
    """Draw ``(mode, {bone: local rotation (3, 3)})`` for the default body's skeleton."""
    modes = list(MODES)
    mode = str(rng.choice(modes, p=list(MODES.values())))
    world: dict[str, np.ndarray] = {}
    lead, other = ("L", "R") if rng.random() < 0.5 else ("R", "L")
    single = mode in ("hand_in_pocket", "hand_at_hem", "hand_to_hair")
    for side, arm_mode in ((lead, mode), (other, "arms_down" if single else mode)):
        for bone, r in _arm(rng, arm_mode).items():
            steps = r if isinstance(r, list) else [r]
            world[f"{bone}.{side}"] = [s if side == "L" else _mirror(s) for s in steps]
    twist = rng.uniform(-0.52, 0.52)
    for bone in ("spine01", "spine02", "spine03"):
        world[bone] = np.array([rng.uniform(-0.05, 0.08), twist / 3, rng.uniform(-0.04, 0.04)])
    world["neck01"] = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.45, 0.45), rng.uniform(-0.1, 0.1)])
    shift = rng.uniform(-0.08, 0.08)
    world["upperleg01.L"] = np.array([rng.uniform(-0.08, 0.05), 0.0, shift + rng.uniform(-0.03, 0.06)])
    world["upperleg01.R"] = np.array([rng.uniform(-0.08, 0.05), 0.0, shift - rng.uniform(-0.03, 0.06)])
    bent = "L" if shift < 0 else "R"
    world[f"lowerleg01.{bent}"] = np.array([rng.uniform(0.0, 0.2), 0.0, 0.0])
    rest = avatar.bodies["default"].bone_rest
    pose = {}
    for bone, steps in world.items():
        limit = LIMITS[bone.split(".")[0].rstrip("0123456789")]
        rotation = np.eye(3)
        for r in steps if isinstance(steps, list) else [steps]:
            angle = np.linalg.norm(r)
            if angle > limit:
                r = r * (limit / angle)
            rotation = skinning.rotation_matrix(r) @ rotation
        pose[bone] = skinning.world_to_local(rest, avatar.bone_index[bone], rotation)
    return mode, pose


# A sleeve on a hanger hangs within 11° of vertical seen from the front (lowered from the A-pose
# by this; version 9: 5-21°, 13° at the median), a little in front of the body (swung forward by
# up to HANGER_FORWARD): real hanging long sleeves lie along the body's sides, and version 9's
# spread ones left real hanging sweaters looking like a tank top with their cuffs at the elbow.
HANGER_DOWN = (0.45, 0.7)
HANGER_FORWARD = 0.1


def hanging_pose(rng: np.random.Generator, avatar: Avatar) -> dict[str, np.ndarray]:
    """A top on a hanger, as shops photograph it: both sleeves hang straight down beside the
    body (upper arms lowered from the A-pose, forearms straightened), nearly symmetric."""
    return _sleeves(rng, avatar, rng.uniform(*HANGER_DOWN), 0.04, 0.0, rng.uniform(0.0, HANGER_FORWARD))


def laid_pose(rng: np.random.Generator, avatar: Avatar) -> dict[str, np.ndarray]:
    """A top laid flat with its sleeves down along the body, as shops lay knits and long
    sleeves: upper arms from a little above the A-pose to beside the body, forearms
    straightened and bent a little in the table's plane, each side on its own."""
    return _sleeves(rng, avatar, rng.uniform(-0.3, 0.45), 0.12, 0.25, 0.0)


def _sleeves(
    rng: np.random.Generator, avatar: Avatar, down: float, jitter: float, bend: float, forward: float
) -> dict[str, np.ndarray]:
    """Both sleeves lowered by ``down`` rad from the A-pose (each side ``± jitter``) and swung
    ``forward`` rad to the front, forearms straightened and bent up to ``bend`` rad about the
    view axis."""
    world = {}
    straight = rng.uniform(0.55, 0.8)
    for side in ("L", "R"):
        upper = np.array([rng.uniform(-0.05, 0.05) - forward, 0.0, -(down + rng.uniform(-jitter, jitter))])
        lower = np.array([straight + rng.uniform(-0.05, 0.05), 0.0, -rng.uniform(0.0, 0.1) + rng.uniform(-bend, bend)])
        world[f"upperarm01.{side}"] = upper if side == "L" else _mirror(upper)
        world[f"lowerarm01.{side}"] = lower if side == "L" else _mirror(lower)
    rest = avatar.bodies["default"].bone_rest
    return {
        bone: skinning.world_to_local(rest, avatar.bone_index[bone], skinning.rotation_matrix(r))
        for bone, r in world.items()
    }
