from pathlib import Path

import numpy as np
import pytest
import trimesh

from services.pipeline.gltf import MeshPart, Skeleton, write_glb
from tests.support.gltf_validator import validate

ROOT = Path(__file__).resolve().parents[3]
COMMITTED = [
    "models/avatars/avatar_apose.glb",
    "models/avatars/avatar_tpose.glb",
    "models/templates/tshirt/garment.glb",
    "models/templates/trousers/garment.glb",
]


@pytest.mark.parametrize("path", COMMITTED)
def test_committed_glbs_have_no_validator_errors(path):
    (report,) = validate(ROOT / path)
    assert report["numErrors"] == 0, report["errors"]


def test_skinned_textured_glb_round_trips(tmp_path):
    rest = np.tile(np.eye(4), (2, 1, 1))
    rest[1, 1, 3] = 1.0
    posed = rest.copy()
    posed[1, :3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    part = MeshPart(
        "quad",
        vertices,
        faces,
        uv=np.array([[0.0, 1.0], [1.0, 1.0], [0.0, 0.0], [1.0, 0.0]]),
        texture=np.full((8, 8, 3), 200, np.uint8),
        joints=np.array([[0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]]),
        weights=np.tile([1.0, 0.0, 0.0, 0.0], (4, 1)),
    )
    path = tmp_path / "quad.glb"
    write_glb(path, [part], Skeleton(["root", "tip"], np.array([-1, 0]), rest, posed))
    (report,) = validate(path)
    assert report["numErrors"] == 0, report["errors"]
    loaded = trimesh.load(path, force="mesh")
    assert len(loaded.faces) == 2
    assert np.allclose(np.sort(loaded.bounds.ravel()), np.sort([[0, 0, 0], [1, 1, 0]], axis=None))


def _matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_quaternions_of_a_batch_rebuild_its_rotations_half_turns_included():
    from services.pipeline.gltf import quaternions

    rng = np.random.default_rng(0)
    rotations = [np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(20)]
    rotations = [r * np.sign(np.linalg.det(r)) for r in rotations]  # proper rotations
    rotations += [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])]  # half turns
    batch = np.stack(rotations)
    q = quaternions(batch * 1.001)  # a little off orthonormal, as a scaled bone is
    assert q.shape == (23, 4) and np.allclose(np.linalg.norm(q, axis=1), 1.0)
    for r, qi in zip(rotations, q, strict=True):
        assert np.allclose(_matrix(qi), r, atol=1e-9)
