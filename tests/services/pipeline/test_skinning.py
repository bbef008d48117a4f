import numpy as np

from services.pipeline import skinning


def _chain() -> tuple[np.ndarray, np.ndarray]:
    """Three bones along +X, one metre apart, bone frames rotated so Y runs along X."""
    rest = np.tile(np.eye(4), (3, 1, 1))
    basis = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    for i in range(3):
        rest[i, :3, :3] = basis
        rest[i, 0, 3] = float(i)
    return rest, np.array([-1, 0, 1])


def test_rotation_matrix_is_orthonormal_and_matches_axis_angle():
    r = skinning.rotation_matrix(np.array([0.0, 0.0, np.pi / 2]))
    assert np.allclose(r @ r.T, np.eye(3))
    assert np.allclose(r @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])


def test_identity_pose_returns_rest_vertices():
    rest, parents = _chain()
    posed = skinning.forward_kinematics(rest, parents, np.tile(np.eye(3), (3, 1, 1)))
    assert np.allclose(posed, rest)
    verts = np.random.default_rng(0).normal(size=(20, 3))
    joints = np.zeros((20, 4), dtype=int)
    weights = np.tile([1.0, 0.0, 0.0, 0.0], (20, 1))
    assert np.allclose(skinning.skin(verts, joints, weights, rest, posed), verts)


def test_rotating_a_bone_carries_its_children_rigidly():
    rest, parents = _chain()
    world = skinning.rotation_matrix(np.array([0.0, 0.0, np.pi / 2]))  # about +Z at bone 1
    rotations = np.tile(np.eye(3), (3, 1, 1))
    rotations[1] = skinning.world_to_local(rest, 1, world)
    posed = skinning.forward_kinematics(rest, parents, rotations)
    assert np.allclose(posed[0], rest[0])
    assert np.allclose(posed[1, :3, 3], [1.0, 0.0, 0.0])
    assert np.allclose(posed[2, :3, 3], [1.0, 1.0, 0.0])  # the child swung up around bone 1
    vertex = np.array([[2.5, 0.0, 0.0]])
    moved = skinning.skin(vertex, np.array([[2, 0, 0, 0]]), np.array([[1.0, 0, 0, 0]]), rest, posed)
    assert np.allclose(moved, [[1.0, 1.5, 0.0]])
