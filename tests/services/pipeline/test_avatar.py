import numpy as np

from services.pipeline.avatar import load_avatar

PRESETS = {"female_slim", "female_average", "female_heavy", "male_slim", "male_average", "male_heavy"}


def test_avatar_has_the_presets_and_a_consistent_rig():
    avatar = load_avatar()
    assert PRESETS <= set(avatar.bodies)
    n = len(avatar.bodies["default"].vertices)
    assert avatar.joints.shape == avatar.weights.shape == (n, 4)
    assert np.allclose(avatar.weights.sum(axis=1), 1.0, atol=1e-5)
    assert avatar.joints.max() < len(avatar.bone_names)
    assert all(p < i for i, p in enumerate(avatar.parents))


def test_avatar_stands_in_gltf_coordinates():
    body = load_avatar().bodies["default"].vertices
    assert abs(body[:, 1].min()) < 1e-6  # feet on the floor
    assert 1.5 < body[:, 1].max() < 2.0  # Y up, metres
    nose = body[body[:, 1] > body[:, 1].max() - 0.15]
    assert nose[:, 2].max() > -nose[:, 2].min()  # the face looks towards +Z


def test_tpose_raises_the_arms_to_horizontal():
    avatar = load_avatar()
    bones = avatar.posed_bones(avatar.named_pose("tpose"))
    for side in ("L", "R"):
        shoulder = bones[avatar.bone_index[f"upperarm01.{side}"], :3, 3]
        elbow = bones[avatar.bone_index[f"lowerarm01.{side}"], :3, 3]
        direction = (elbow - shoulder) / np.linalg.norm(elbow - shoulder)
        assert abs(direction[1]) < 0.05
    left = bones[avatar.bone_index["lowerarm01.L"], 0, 3]
    assert left > 0  # the wearer's left is +X
