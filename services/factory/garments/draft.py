"""Pattern measurements drafted from the avatar in T-pose: sizes plus ease."""

import numpy as np

from api_schemas.garments import GarmentType
from services.factory.avatar.measure import (
    ARM_BONES,
    HEAD_BONES,
    arm_radius,
    crotch_height,
    dominant_bones,
    section,
    top_surface,
)
from services.pipeline.avatar import Avatar

EASE_CHEST = 0.03  # per quarter of the girth
EASE_HIP = 0.02
WRIST_CLEARANCE = 0.01  # a long sleeve's cuff ends this far short of the wrist joint
SHORTS_INSEAM = 0.18  # metres below the crotch: mid-thigh
LIFT = 0.012  # collar and shoulder seams sit this far above the skin
# The simulation keeps cloth 8 mm off the skin (4 mm body + 4 mm cloth collision distance),
# which adds this much to every girth the garment has to go around.
CLEARANCE = 2 * np.pi * 0.008


def _parts(avatar: Avatar) -> tuple[np.ndarray, np.ndarray]:
    dom = dominant_bones(avatar.bone_names, avatar.joints, avatar.weights)
    arm = np.array([d.startswith(ARM_BONES) for d in dom])
    head = np.array([d.startswith(HEAD_BONES) for d in dom])
    return arm, head


def top_measurements(garment: GarmentType, avatar: Avatar, body: np.ndarray, bones: np.ndarray) -> dict[str, float]:
    """Measurements for ``top_pattern`` from the T-posed ``body (n, 3)`` and ``bones``."""
    arm, head = _parts(avatar)
    torso = body[~arm & ~head]
    joint = bones[avatar.bone_index["upperarm01.L"], :3, 3]
    axis = bones[avatar.bone_index["upperarm01.L"], :3, 1]
    left_arm = body[arm & (body[:, 0] > 0)]
    armpit_body = float(left_arm[left_arm[:, 0] < joint[0] + 0.12][:, 1].min())
    armpit_y = armpit_body - 0.035
    chest = max(
        (section(torso, y) for y in np.linspace(armpit_y - 0.12, armpit_y, 7)),
        key=lambda s: s.perimeter,
    )
    hem_y = float(bones[avatar.bone_index["upperleg01.L"], 1, 3]) - 0.03
    hip = section(body[~arm], hem_y)
    neck_x = float(np.abs(body[head & (np.abs(body[:, 1] - (joint[1] + 0.12)) < 0.01)][:, 0]).max()) + 0.02
    shoulder_x = float(joint[0]) + 0.03
    neck_y = top_surface(body[~head], neck_x) + LIFT
    shoulder_y = top_surface(body, shoulder_x) + LIFT
    chest_half = chest.perimeter / 4 + EASE_CHEST
    r_arm = arm_radius(left_arm, joint, axis, shoulder_x - joint[0] + 0.06)
    r_cuff = arm_radius(left_arm, joint, axis, shoulder_x - joint[0] + 0.19)
    # The sleeve cap must match the armhole it is sewn into (the Bezier is ~7% longer
    # than its chord); drop the armpit until it is wide enough for the arm.
    arm_girth = 2 * np.pi * (r_arm + 0.03)
    while 2 * np.hypot(chest_half - shoulder_x, shoulder_y - armpit_y) * 1.07 < arm_girth:
        armpit_y -= 0.005
    sleeve_width = 2 * np.hypot(chest_half - shoulder_x, shoulder_y - armpit_y) * 1.07
    m = {
        "armpit_y": armpit_y,
        "hem_y": hem_y,
        "neck_x": neck_x,
        "neck_y": neck_y,
        "shoulder_x": shoulder_x,
        "shoulder_y": shoulder_y,
        "chest_half": chest_half,
        "hem_half": max(chest_half, hip.perimeter / 4 + EASE_CHEST),
        "front_neck_drop": 0.075,
        "back_neck_drop": 0.02,
        "sleeve_width": float(sleeve_width),
        "cuff_width": float(min(sleeve_width * 0.95, max(2 * np.pi * (r_cuff + 0.03), sleeve_width * 0.85))),
        "sleeve_length": 0.19,
        "cap_height": 0.07,  # a relaxed cap: the sleeve is sewn in T-pose but worn in A-pose
        "chest_girth_body": chest.perimeter,
        "hip_girth_body": hip.perimeter,
    }
    if garment is GarmentType.long_sleeve:
        m |= _long_sleeve(avatar, bones, left_arm, m)
    elif garment is GarmentType.tank_top:
        # A scooped neck 2 cm wider, straps 5 cm wide, an armhole 3 cm deeper than a sleeve's.
        neck = neck_x + 0.02
        m |= {"neck_x": neck, "shoulder_x": neck + 0.05, "armpit_y": armpit_y - 0.03}
        m |= {"front_neck_drop": 0.11, "back_neck_drop": 0.04}
        m["neck_y"] = top_surface(body[~head], neck) + LIFT
        m["shoulder_y"] = top_surface(body, m["shoulder_x"]) + LIFT
    return m


def _long_sleeve(avatar: Avatar, bones: np.ndarray, left_arm: np.ndarray, m: dict[str, float]) -> dict[str, float]:
    """Sleeve length and cuff of a long sleeve: to the wrist, along the upper arm and the
    forearm (which the T-pose bends forward), with the cuff around the wrist."""
    shoulder, elbow, wrist = (bones[avatar.bone_index[f"{b}.L"], :3, 3] for b in ("upperarm01", "lowerarm01", "wrist"))
    forearm = np.linalg.norm(wrist - elbow)
    reach = np.linalg.norm(elbow - shoulder) + forearm - (m["shoulder_x"] - shoulder[0])
    r_wrist = arm_radius(left_arm, elbow, (wrist - elbow) / forearm, forearm - 0.03)
    return {
        "sleeve_length": float(reach - m["cap_height"] - WRIST_CLEARANCE),
        "cuff_width": float(2 * np.pi * (r_wrist + 0.015)),
        "elbow_along": float(np.linalg.norm(elbow - shoulder) - (m["shoulder_x"] - shoulder[0])),
    }


def bottom_measurements(garment: GarmentType, avatar: Avatar, body: np.ndarray, bones: np.ndarray) -> dict[str, float]:
    """Measurements for ``bottom_pattern`` from the posed ``body (n, 3)``: trousers to the
    ankle, shorts to mid-thigh."""
    arm, _ = _parts(avatar)
    lower = body[~arm]
    hip_joint = float(bones[avatar.bone_index["upperleg01.L"], 1, 3])
    knee_y = float(bones[avatar.bone_index["lowerleg01.L"], 1, 3])
    ankle_y = float(bones[avatar.bone_index["foot.L"], 1, 3])
    crotch_y = crotch_height(lower) - 0.045
    waist_y = hip_joint + 0.09
    hip_y = float(max(np.linspace(crotch_y + 0.06, waist_y - 0.04, 8), key=lambda y: section(lower, y).perimeter))
    hip = section(lower, hip_y).perimeter
    # The elastic waistband grips; the cloth above the hips must still go around the belly.
    waist = max(section(lower, y).perimeter for y in np.linspace(hip_y, waist_y, 6))
    left = lower[lower[:, 0] > 0.005]
    thigh = section(left, crotch_y - 0.03).perimeter
    knee = max(section(left, y).perimeter for y in np.linspace(knee_y - 0.2, knee_y, 5))  # knee or calf
    hem_y = ankle_y + 0.03
    if garment is GarmentType.shorts:
        hem_y = crotch_y - SHORTS_INSEAM
        # The hem goes around the thigh there; the "knee" of the outseam sits just above it.
        knee = section(left, hem_y).perimeter + 0.04
        knee_y = hem_y + 0.03
    m = {
        "waist_y": waist_y,
        "hip_y": hip_y,
        "crotch_y": crotch_y,
        "knee_y": knee_y,
        "hem_y": hem_y,
        "seat_y": crotch_y + 0.09,
        "back_rise": 0.025,
        "hip_girth_body": hip,
        "waist_girth_body": waist,
        "thigh_girth_body": thigh,
    }
    for kind, shift, ext in (("front", -0.01, 0.05), ("back", 0.01, 0.10)):
        m[f"{kind}_waist_half"] = (waist + CLEARANCE) / 4 + EASE_HIP / 2 + shift
        m[f"{kind}_hip_half"] = (hip + CLEARANCE) / 4 + EASE_HIP + shift
        m[f"{kind}_crotch_ext"] = ext
        m[f"{kind}_thigh"] = (thigh + CLEARANCE) / 2 + 0.04 + 2 * shift
        m[f"{kind}_knee"] = (knee + CLEARANCE) / 2 + 0.05 + 2 * shift
        m[f"{kind}_hem"] = (knee + CLEARANCE) / 2 + 0.03 + 2 * shift
        m[f"{kind}_center_x"] = 0.008 if kind == "front" else 0.025
    return m
