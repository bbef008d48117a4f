import numpy as np
import pytest

from api_schemas.garments import LANDMARK_NAMES, GarmentType
from services.factory.synth import straps
from services.pipeline.template import load_template

TANK = GarmentType.tank_top


def _cut(s: straps.Straps):
    t = load_template(TANK.value)
    v = t.vertices.astype(np.float64)
    faces, moved, shift = straps.cut(t, TANK, v, s)
    return t, v + shift, faces, moved


def _at(t, v, name: str) -> np.ndarray:
    return v[t.landmark_vertices[LANDMARK_NAMES[TANK].index(name)]]


def test_a_camisole_keeps_the_body_below_its_edge_and_two_thin_straps_above():
    s = straps.Straps(edge=0.03, dip=0.0, half_width=0.013)
    t, v, faces, _ = _cut(s)
    armpit = (_at(t, v, "armpit_left")[1] + _at(t, v, "armpit_right")[1]) / 2
    centroid = v[faces].mean(axis=1)
    assert (centroid[:, 1] < armpit + s.edge).sum() == (v[t.faces].mean(axis=1)[:, 1] < armpit + s.edge).sum()
    high = centroid[centroid[:, 1] > armpit + s.edge + 0.05]
    assert len(high) > 10
    for sign in (-1, 1):  # one strap a side, a few centimetres wide
        side = high[np.sign(high[:, 0]) == sign]
        assert 0 < np.ptp(side[:, 0]) < 0.04
    assert len(t.faces) - len(faces) > 500


def test_the_neck_and_shoulder_points_move_to_the_straps_and_the_front_neck_to_the_edge():
    s = straps.Straps(edge=0.05, dip=0.04, half_width=0.014)
    t, v, faces, moved = _cut(s)
    assert set(moved) == {"neck_front", "neck_left", "neck_right", "shoulder_left", "shoulder_right"}
    for i in moved.values():
        assert i in faces
    armpit = (_at(t, v, "armpit_left")[1] + _at(t, v, "armpit_right")[1]) / 2
    assert abs(v[moved["neck_front"], 1] - (armpit + s.edge - s.dip)) < 0.02
    for side in ("left", "right"):
        neck, shoulder = v[moved[f"neck_{side}"]], v[moved[f"shoulder_{side}"]]
        assert np.sign(neck[0]) == np.sign(shoulder[0]) == np.sign(_at(t, v, f"shoulder_{side}")[0])
        assert 0.01 < abs(shoulder[0]) - abs(neck[0]) < 0.06  # across one strap
        assert neck[1] > armpit + s.edge + 0.1


def test_only_a_tank_top_is_cut_to_straps():
    t = load_template(GarmentType.tshirt.value)
    with pytest.raises(ValueError, match="tshirt"):
        straps.cut(t, GarmentType.tshirt, t.vertices, straps.Straps(0.03, 0.0, 0.012))


def test_straps_are_drawn_in_their_ranges():
    rng = np.random.default_rng(0)
    drawn = [straps.sample_straps(rng) for _ in range(400)]
    cut = [s for s in drawn if s is not None]
    assert 0.3 < len(cut) / len(drawn) < 0.5
    for s in cut:
        assert straps.EDGE[0] <= s.edge <= straps.EDGE[1] and straps.DIP[0] <= s.dip <= straps.DIP[1]
        assert straps.HALF_WIDTH[0] <= s.half_width <= straps.HALF_WIDTH[1]
        assert s.to_json()["shape"] == "camisole"


def test_the_edges_lie_on_the_cut_lines_not_on_saw_teeth():
    s = straps.Straps(edge=0.04, dip=0.0, half_width=0.012)
    t, v, faces, _ = _cut(s)
    armpit = (_at(t, v, "armpit_left")[1] + _at(t, v, "armpit_right")[1]) / 2
    rest = t.vertices.astype(np.float64)  # the neck and shoulder points move with the cut
    sides = [abs(_at(t, rest, f"{p}_{s}")[0]) for p in ("neck", "shoulder") for s in ("left", "right")]
    strap_x = sum(sides) / 4
    used = np.unique(faces)
    off = np.abs(np.abs(v[used, 0]) - strap_x)
    assert v[used[off > s.half_width + 0.02], 1].max() <= armpit + s.edge + 1e-6  # the edge across
    high = used[v[used, 1] > armpit + s.edge + 0.03]
    assert (np.abs(np.abs(v[high, 0]) - strap_x) <= s.half_width + 1e-6).all()  # the straps' sides
