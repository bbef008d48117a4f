import numpy as np

from services.factory.avatar import props
from services.pipeline.avatar import load_avatar


def _kit():
    avatar = load_avatar()
    return avatar, props.PropKit(avatar), avatar.bodies["default"].vertices.astype(np.float64)


def test_a_front_lock_falls_from_beside_the_head_onto_the_chest_without_entering_it():
    avatar, kit, body = _kit()
    jaw = kit.head[1] - 0.04
    for seed in range(10):
        side = 1.0 if seed % 2 else -1.0
        lock = props._lock(avatar, body, kit.head, kit.top, side, 0.45, np.random.default_rng(seed))
        v = lock.vertices
        assert (np.sign(v[:, 0]) == side).all()  # on its own side
        assert np.allclose(lock.weights.sum(axis=1), 1.0) and lock.faces.max() < len(v)
        low = v[v[:, 1] < jaw - 0.12]
        assert len(low) and low[:, 2].min() > kit.head[2] + 0.05  # in front of the chest, not behind
        for x, y, z in low:  # and in front of the skin at every spot
            near = body[(np.abs(body[:, 1] - y) < 0.01) & (np.abs(body[:, 0] - x) < 0.01)]
            assert not len(near) or z > near[:, 2].max()


def test_long_hair_has_front_locks_about_as_often_as_drawn():
    _, kit, body = _kit()
    plain = len(kit.hair(body, "short", np.random.default_rng(0)).vertices) + 14 * 40  # the scalp and curtain
    with_locks = sum(len(kit.hair(body, "long", np.random.default_rng(s)).vertices) > plain for s in range(60))
    assert 0.3 < with_locks / 60 < 0.6  # props.FRONT_LOCKS: 45 % have one or two


def test_short_hair_is_the_scalp_alone():
    _, kit, body = _kit()
    hair = kit.hair(body, "short", np.random.default_rng(0))
    assert hair.vertices[:, 1].min() > kit.head[1] - 0.1
