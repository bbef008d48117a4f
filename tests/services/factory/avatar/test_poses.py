import numpy as np

from services.factory.avatar.poses import MODES, sample_pose
from services.pipeline.avatar import load_avatar


def test_pose_modes_and_rotations():
    avatar = load_avatar()
    assert abs(sum(MODES.values()) - 1.0) < 1e-9
    seen = set()
    for i in range(60):
        mode, pose = sample_pose(np.random.default_rng(i), avatar)
        seen.add(mode)
        for r in pose.values():
            assert np.allclose(r @ r.T, np.eye(3), atol=1e-9)
    assert seen == set(MODES)
    a = sample_pose(np.random.default_rng(7), avatar)
    b = sample_pose(np.random.default_rng(7), avatar)
    assert a[0] == b[0] and all(np.array_equal(a[1][k], b[1][k]) for k in a[1])


def test_a_hanging_pose_lowers_both_sleeves_beside_the_body():
    from services.factory.avatar.poses import hanging_pose
    from services.pipeline import skinning

    avatar = load_avatar()
    rest = avatar.bodies["default"].bone_rest
    pose = hanging_pose(np.random.default_rng(3), avatar)
    assert set(pose) == {"upperarm01.L", "upperarm01.R", "lowerarm01.L", "lowerarm01.R"}
    posed = skinning.forward_kinematics(rest, avatar.parents, skinning.pose_rotations(avatar.bone_names, pose))
    for side in ("L", "R"):
        shoulder = rest[avatar.bone_index[f"upperarm01.{side}"], :3, 3]
        for frames in (rest, posed):
            assert frames[avatar.bone_index[f"lowerarm01.{side}"], 1, 3] < shoulder[1]
        wrist = {
            name: f[avatar.bone_index[f"lowerarm01.{side}"], :3, 3] for name, f in (("rest", rest), ("posed", posed))
        }
        # lower and closer to the body's side than in the A-pose
        assert wrist["posed"][1] < wrist["rest"][1] and abs(wrist["posed"][0]) < abs(wrist["rest"][0])


def test_sleeves_on_a_hanger_hang_near_vertical_and_not_behind_the_body():
    from services.factory.avatar.poses import hanging_pose
    from services.pipeline import skinning

    avatar = load_avatar()
    rest = avatar.bodies["default"].bone_rest
    for seed in range(12):
        pose = hanging_pose(np.random.default_rng(seed), avatar)
        posed = skinning.forward_kinematics(rest, avatar.parents, skinning.pose_rotations(avatar.bone_names, pose))
        for side in ("L", "R"):
            shoulder, wrist = (posed[avatar.bone_index[f"{b}.{side}"], :3, 3] for b in ("upperarm01", "wrist"))
            arm = wrist - shoulder
            # seen from the front; version 9's 5-21° read as a tank top's outline on real sweaters
            assert np.degrees(np.arctan2(abs(arm[0]), -arm[1])) < 12
            assert wrist[2] > shoulder[2]


def test_a_laid_pose_keeps_the_sleeves_below_the_shoulders_each_side_on_its_own():
    from services.factory.avatar.poses import laid_pose
    from services.pipeline import skinning

    avatar = load_avatar()
    rest = avatar.bodies["default"].bone_rest
    heights = []
    for seed in range(8):
        pose = laid_pose(np.random.default_rng(seed), avatar)
        assert set(pose) == {"upperarm01.L", "upperarm01.R", "lowerarm01.L", "lowerarm01.R"}
        posed = skinning.forward_kinematics(rest, avatar.parents, skinning.pose_rotations(avatar.bone_names, pose))
        elbow = {s: posed[avatar.bone_index[f"lowerarm01.{s}"], :3, 3] for s in ("L", "R")}
        for side in ("L", "R"):
            assert elbow[side][1] < rest[avatar.bone_index[f"upperarm01.{side}"], 1, 3]
        heights.append(elbow["L"][1] - elbow["R"][1])
    assert np.ptp(heights) > 0.01  # not mirrored copies of one another


def _posed_in_mode(avatar, mode: str, draws: int) -> list[np.ndarray]:
    """The posed bone frames of the draws of ``sample_pose`` (seeds 0..draws-1) in ``mode``."""
    from services.pipeline import skinning

    rest = avatar.bodies["default"].bone_rest
    out = []
    for i in range(draws):
        drawn, pose = sample_pose(np.random.default_rng(i), avatar)
        if drawn == mode:
            out.append(
                skinning.forward_kinematics(rest, avatar.parents, skinning.pose_rotations(avatar.bone_names, pose))
            )
    return out


def test_arms_down_reaches_arms_hanging_against_the_body():
    avatar = load_avatar()
    angles = []
    for posed in _posed_in_mode(avatar, "arms_down", 200):
        for side in ("L", "R"):
            elbow, shoulder = (posed[avatar.bone_index[f"{b}01.{side}"], :3, 3] for b in ("lowerarm", "upperarm"))
            upper = elbow - shoulder
            angles.append(np.degrees(np.arctan2(abs(upper[0]), -upper[1])))
    # the rest A-pose holds the upper arms 41.6 degrees out; real catalog arms hang nearly straight
    assert min(angles) < 12 and max(angles) > 30


def test_hands_in_front_meet_before_the_hips():
    avatar = load_avatar()
    rest = avatar.bodies["default"].bone_rest
    hips = rest[avatar.bone_index["upperleg01.L"], :3, 3]
    chest = rest[avatar.bone_index["upperarm01.L"], 1, 3]
    spine = avatar.bone_index["spine03"]
    inward = []
    for posed in _posed_in_mode(avatar, "hands_in_front", 300):
        twist = posed[spine, :3, :3] @ rest[spine, :3, :3].T  # the torso's turn, which the arms follow
        for side, outward in (("L", 1.0), ("R", -1.0)):
            elbow, wrist = (posed[avatar.bone_index[f"{b}.{side}"], :3, 3] for b in ("lowerarm01", "wrist"))
            forearm = twist.T @ (wrist - elbow)
            # in front of the hips and below the chest, the forearm forward and (nearly always) in
            assert wrist[2] > hips[2] + 0.05 and hips[1] - 0.1 < wrist[1] < chest and forearm[2] > 0
            inward.append(forearm[0] * outward < 0)
    assert len(inward) >= 20 and np.mean(inward) > 0.9
