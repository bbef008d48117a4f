import numpy as np
import pytest

from api_schemas.garments import LANDMARK_NAMES, GarmentType
from services.factory.synth import necklines
from services.pipeline.template import load_template


def _cut(garment: GarmentType, shape: str, depth: float, width: float):
    t = load_template(garment.value)
    v = t.vertices.astype(np.float64)
    faces, moved = necklines.cut(t, garment, v, necklines.Neckline(shape, depth, width))
    return t, v, faces, moved


def test_a_crew_neck_keeps_the_template():
    t, _, faces, moved = _cut(GarmentType.tshirt, "crew", 0.0, 0.9)
    assert faces is t.faces and moved == {}


@pytest.mark.parametrize("garment", [GarmentType.tshirt, GarmentType.long_sleeve, GarmentType.tank_top])
@pytest.mark.parametrize("shape", ["scoop", "v"])
def test_an_opening_cuts_only_the_front_and_lowers_the_front_neck_point(garment, shape):
    t, v, faces, moved = _cut(garment, shape, 0.1, 0.9)
    kept = {tuple(f) for f in faces.tolist()}
    removed = np.array([f for f in t.faces.tolist() if tuple(f) not in kept])
    assert 20 < len(removed) and len(faces) + len(removed) == len(t.faces)
    front = t.panel_names.index("front")
    assert (t.vertex_panel[removed] == front).all()  # the back, sleeves and straps stay whole
    names = LANDMARK_NAMES[garment]
    old = v[t.landmark_vertices[names.index("neck_front")]]
    new = v[moved["neck_front"]]
    assert set(moved) == {"neck_front"}  # an opening narrower than the neck keeps its sides
    assert 0.06 < old[1] - new[1] < 0.11 and abs(new[0] - old[0]) < 0.03
    assert moved["neck_front"] in faces  # on the garment that is left, at the opening's edge
    assert moved["neck_front"] in removed


def test_a_v_is_narrower_than_a_scoop_of_the_same_depth():
    t, _, scoop, _ = _cut(GarmentType.tshirt, "scoop", 0.12, 0.9)
    _, _, v, _ = _cut(GarmentType.tshirt, "v", 0.12, 0.9)
    assert len(t.faces) - len(v) < len(t.faces) - len(scoop)


def test_an_opening_wider_than_the_neck_moves_its_sides_out():
    t, v, _, moved = _cut(GarmentType.tshirt, "scoop", 0.08, 1.3)
    names = LANDMARK_NAMES[GarmentType.tshirt]
    for side in ("neck_left", "neck_right"):
        old = v[t.landmark_vertices[names.index(side)]]
        assert abs(v[moved[side], 0]) > abs(old[0]) + 0.005


def test_necklines_are_drawn_in_their_ranges():
    rng = np.random.default_rng(0)
    drawn = [necklines.sample_neckline(rng) for _ in range(300)]
    assert {n.shape for n in drawn} == set(necklines.NECKLINES)
    for n in drawn:
        lo, hi = necklines.NECKLINES[n.shape][1]
        assert lo <= n.depth <= hi and necklines.WIDTH[0] <= n.width <= necklines.WIDTH[1]
        assert n.to_json()["shape"] == n.shape
