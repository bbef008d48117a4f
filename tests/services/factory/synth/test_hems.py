import numpy as np
import pytest

from api_schemas.garments import LANDMARK_NAMES, GarmentType
from services.factory.synth import hems
from services.pipeline.template import load_template


def _cut(share: float):
    t = load_template(GarmentType.trousers.value)
    v = t.vertices.astype(np.float64)
    faces, moved = hems.cut_legs(t, GarmentType.trousers, v, share)
    return t, v, faces, moved


def test_full_length_keeps_the_template():
    t, _, faces, moved = _cut(0.0)
    assert faces is t.faces and moved == {}


@pytest.mark.parametrize("share", [0.1, 0.3])
def test_a_cut_shortens_both_legs_and_moves_each_hem_to_its_edge(share):
    t, v, faces, moved = _cut(share)
    names = LANDMARK_NAMES[GarmentType.trousers]
    at = {n: v[t.landmark_vertices[names.index(n)]] for n in names}
    crotch, hem = at["crotch"][1], np.mean([at[n][1] for n in hems.HEMS])
    cut_y = hem + share * (crotch - hem)
    assert len(faces) < len(t.faces) and v[faces].mean(axis=1)[:, 1].min() >= cut_y
    assert set(moved) == set(hems.HEMS)
    for name, vertex in moved.items():
        assert vertex in faces  # on what is left, at its lowest edge
        assert abs(v[vertex, 1] - cut_y) < 0.04, name
        assert np.sign(v[vertex, 0]) == np.sign(at[name][0])  # on its own leg
    for side in ("left", "right"):  # the side seam is farther out than the inseam
        assert abs(v[moved[f"hem_{side}_outer"], 0]) > abs(v[moved[f"hem_{side}_inner"], 0]) + 0.05
    assert "waist_left" not in moved and "crotch" not in moved


def test_a_longer_cut_removes_more():
    _, _, ankle, _ = _cut(0.1)
    _, _, capri, _ = _cut(0.3)
    assert len(capri) < len(ankle)


def test_lengths_are_drawn_in_their_ranges():
    rng = np.random.default_rng(0)
    drawn = [hems.sample_length(rng) for _ in range(300)]
    assert {name for name, _ in drawn} == set(hems.TROUSER_LENGTHS)
    for name, share in drawn:
        lo, hi = hems.TROUSER_LENGTHS[name][1]
        assert lo <= share <= hi
