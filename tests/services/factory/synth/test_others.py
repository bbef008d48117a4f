import cv2
import numpy as np

from services.factory.synth import others
from services.pipeline.avatar import load_avatar
from services.pipeline.template import load_template


def _body():
    """The avatar and its trunk and legs (what holds a skirt) in the rest pose."""
    from services.factory.avatar.measure import dominant_bones
    from services.factory.synth.generator import SKIRT_BONES

    avatar = load_avatar()
    dom = dominant_bones(avatar.bone_names, avatar.joints, avatar.weights)
    keep = [d.startswith(SKIRT_BONES) for d in dom]
    return avatar, avatar.bodies["default"].vertices.astype(np.float64)[keep]


def test_a_skirt_hangs_from_the_waist_outside_the_body():
    avatar, body = _body()
    v, faces, uv = others.skirt(body, 1.05, 0.5, 0.2, np.random.default_rng(0), rings=10, around=32)
    assert v.shape == (330, 3) and faces.max() < len(v) and uv.shape == (330, 2)
    assert np.isclose(v[:, 1].max(), 1.05) and np.isclose(v[:, 1].min(), 0.55)
    for h in (1.0, 0.8, 0.6):  # every ring encloses the trunk and thighs at its height
        ring = v[np.isclose(v[:, 1], v[np.argmin(np.abs(v[:, 1] - h)), 1])]
        slab = body[np.abs(body[:, 1] - ring[0, 1]) < 0.015]
        contour = ring[:, [0, 2]].astype(np.float32)[:, None]
        inside = [cv2.pointPolygonTest(contour, (float(x), float(z)), False) > 0 for x, _, z in slab]
        assert len(slab) > 10 and all(inside)


def test_a_skirt_flares_outwards_down_its_length():
    _, body = _body()
    v, _, _ = others.skirt(body, 1.05, 0.6, 0.4, np.random.default_rng(1), rings=12, around=32)
    radius = np.hypot(v[:, 0], v[:, 2]).reshape(12, 33).mean(axis=1)
    assert (np.diff(radius) >= -1e-9).all() and radius[-1] > radius[0] + 0.2


def test_an_open_front_removes_only_the_front_centre():
    rng = np.random.default_rng(2)
    v = rng.uniform(-0.3, 0.3, (2000, 3))
    v[:, 1] += 1.2
    faces = rng.integers(0, 2000, (3000, 3))
    kept = others.open_front(v, faces, 0.08)
    centroid = v[kept].mean(axis=1)
    front = centroid[:, 2] > np.median(v[:, 2])
    assert 0 < len(kept) < len(faces)
    assert not (front & (np.abs(centroid[:, 0]) < 0.08) & (centroid[:, 1] < v[:, 1].max() - 0.04)).any()
    every = v[faces].mean(axis=1)
    strip = (every[:, 2] > np.median(v[:, 2])) & (np.abs(every[:, 0]) < 0.08) & (every[:, 1] < v[:, 1].max() - 0.04)
    assert len(kept) == (~strip).sum()  # nothing else is cut: the back, the sides, the collar stay


def test_pieces_take_the_skinning_of_the_nearest_body_vertex():
    avatar = load_avatar()
    body = avatar.bodies["default"].vertices.astype(np.float64)
    points = body[[10, 500, 4000]] + 0.001
    joints, weights = others.bind(points, body, avatar.joints, avatar.weights)
    assert np.array_equal(joints, avatar.joints[[10, 500, 4000]])
    assert np.allclose(weights, avatar.weights[[10, 500, 4000]])


def test_a_skirt_uv_runs_once_around_with_its_seam_at_the_back():
    _, body = _body()
    v, faces, uv = others.skirt(body, 1.05, 0.5, 0.2, np.random.default_rng(0), rings=10, around=32)
    assert uv[:, 0].min() == 0 and uv[:, 0].max() == 1 and np.allclose(uv[:, 1], 1.05 - v[:, 1])
    span = np.ptp(uv[faces, 0], axis=1)
    assert span.max() < 1.5 / 32  # no face smears the whole texture across the skirt
    seam = v[np.isin(uv[:, 0], [0.0, 1.0])]
    front = v[np.isclose(uv[:, 0], 0.5)]
    assert seam[:, 2].max() < front[:, 2].min() - 0.1  # z forward: the seam is behind


def test_a_tucked_skirt_starts_inside_its_untucked_top_ring():
    _, body = _body()
    plain, _, _ = others.skirt(body, 1.05, 0.5, 0.2, np.random.default_rng(4), rings=10, around=32)
    tucked, _, uv = others.skirt(body, 1.05, 0.5, 0.2, np.random.default_rng(4), rings=10, around=32, tuck=0.02)
    top = uv[:, 1] == 0
    center = plain[top][:, [0, 2]].mean(axis=0)
    inward = np.linalg.norm(plain[top][:, [0, 2]] - center, axis=1) - np.linalg.norm(
        tucked[top][:, [0, 2]] - center, axis=1
    )
    assert np.allclose(np.linalg.norm(plain[top] - tucked[top], axis=1), 0.02) and (inward > 0.01).all()
    assert np.array_equal(plain[~top], tucked[~top])


def test_a_bodice_stops_at_its_cut_and_holds_its_skirt_out():
    _, body = _body()
    t = load_template("tank_top")
    top = t.vertices.astype(np.float64)
    cut = float(np.percentile(top[:, 1], 30))
    torso = np.ones(len(top), bool)
    faces, band = others.bodice(top, t.faces, cut, torso)
    assert 0 < len(faces) < len(t.faces) and (top[faces].mean(axis=1)[:, 1] >= cut).all()
    assert len(band) and (np.abs(band[:, 1] - cut) < 0.03).all()
    v, _, _ = others.skirt(np.concatenate([body, band]), cut, 0.5, 0.0, np.random.default_rng(3), rings=8, around=32)
    ring = v[:33, [0, 2]].astype(np.float32)[:, None]  # the skirt's waist encloses the bodice there
    near = band[np.abs(band[:, 1] - cut) < 0.01]
    assert len(near) and all(cv2.pointPolygonTest(ring, (float(x), float(z)), False) >= 0 for x, _, z in near)


def test_only_the_torso_holds_a_dress_skirt_out():
    """A long sleeve's cuff hangs by the hips in the rest pose: it must not widen the skirt."""
    t = load_template("long_sleeve")
    v = t.vertices.astype(np.float64)
    torso = np.isin(t.vertex_panel, [t.panel_names.index("front"), t.panel_names.index("back")])
    cuff = v[~torso][:, 1].min()
    _, band = others.bodice(v, t.faces, cuff + 0.01, torso)
    _, every = others.bodice(v, t.faces, cuff + 0.01, np.ones(len(v), bool))
    assert len(band) and len(every) > len(band)
    assert np.abs(band[:, 0]).max() < np.abs(every[:, 0]).max() - 0.05
