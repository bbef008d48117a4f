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
