import numpy as np

from api_schemas.garments import GarmentType
from services.pipeline.correspondence import COORD_CENTER, COORD_SCALE, field_of
from services.pipeline.landmarks import Letterbox
from services.pipeline.views import canonical_views


def raw_output(views, canonical: np.ndarray, log_scale: float = -3.0, front: float = 4.0) -> np.ndarray:
    """The network's raw output ``(4, gh, gw)`` that puts every cell at ``canonical (gh, gw, 2)``."""
    metres = views.metres_of(canonical)
    units = (metres - COORD_CENTER) / COORD_SCALE
    gh, gw = canonical.shape[:2]
    return np.stack([units[..., 0], units[..., 1], np.full((gh, gw), log_scale), np.full((gh, gw), front)])


def test_cells_map_through_the_letterbox_and_the_output_units():
    views = canonical_views(GarmentType.tshirt, 256)
    canonical = np.dstack(np.meshgrid(np.linspace(30, 90, 48), np.linspace(40, 120, 64)))
    box = Letterbox(scale=0.25, offset_x=0.0, offset_y=0.0)  # a 768x1024 photo into 192x256
    field = field_of(raw_output(views, canonical), box, (256, 192))
    assert field.metres.shape == (64, 48, 2) and field.photo_xy.shape == (64, 48, 2)
    assert np.allclose(views.canonical_of(field.metres), canonical)
    assert np.allclose(field.photo_xy[0, 0], [8.0, 8.0])  # cell centre 2 input pixels in, times 4
    assert np.allclose(field.photo_xy[-1, -1], [768 - 8.0, 1024 - 8.0])
    assert np.allclose(field.scale, COORD_SCALE * np.exp(-3.0)) and (field.front > 0.98).all()


def test_points_keep_the_sure_front_cells_of_the_garment_on_its_silhouette():
    views = canonical_views(GarmentType.tshirt, 256)
    gh, gw = 16, 12
    inside = np.argwhere(views.silhouette > 0)[:, ::-1] + 0.5  # canonical pixels on the garment
    canonical = inside[np.linspace(0, len(inside) - 1, gh * gw).astype(int)].reshape(gh, gw, 2)
    canonical[0, 0] = [1.0, 1.0]  # in the margin, off the garment
    out = raw_output(views, canonical)
    out[2, 1, :] = 0.0  # a row of unsure cells
    out[3, 2, :] = -4.0  # a row facing away
    field = field_of(out, Letterbox(scale=1.0, offset_x=0.0, offset_y=0.0), (gh * 4, gw * 4))
    mask = np.ones((gh * 4, gw * 4), bool)
    mask[:, : gw * 2] = False  # the photo's left half is not garment
    c, p, scale = field.points(views, mask, max_scale=0.1, max_points=1000)
    assert np.allclose(scale, COORD_SCALE * np.exp(-3.0))
    assert len(c) == len(p) == (gh - 2) * (gw // 2)  # right half, less the two rows
    assert (p[:, 0] > gw * 2).all()
    assert np.allclose(views.canonical_of(views.metres_of(c)), c)
    c2, _, _ = field.points(views, np.ones_like(mask), max_scale=0.1, max_points=1000)
    assert len(c2) == (gh - 2) * gw - 1  # the cell off the silhouette is dropped
    assert len(field.points(views, mask, 0.1, 10)[0]) == 10


def test_points_beyond_the_cap_are_thinned_evenly():
    views = canonical_views(GarmentType.trousers, 256)
    inside = np.argwhere(views.silhouette > 0)[:, ::-1] + 0.5
    canonical = inside[np.linspace(0, len(inside) - 1, 24).astype(int)].reshape(4, 6, 2)
    field = field_of(raw_output(views, canonical), Letterbox(1.0, 0.0, 0.0), (16, 24))
    c, _, _ = field.points(views, np.ones((16, 24), bool), max_scale=1.0, max_points=3)
    assert np.allclose(c, canonical.reshape(-1, 2)[[0, 12, 23]])


def test_a_window_s_field_lands_where_the_window_is_in_the_photo():
    """The landmark network may have seen a wide photo's centre window (``Prediction.window``):
    the field of the window, predicted with it, sits in the photo's coordinates."""
    from services.pipeline.correspondence import CorrespondenceModel
    from services.pipeline.digitize import MODELS

    model = CorrespondenceModel(MODELS / "correspondence.onnx")
    rng = np.random.default_rng(0)
    photo = rng.integers(0, 256, (300, 360, 3), np.uint8)
    heatmaps = rng.random((22, 64, 48), np.float32)
    window = (70, 0, 295, 300)
    alone = model.predict(np.ascontiguousarray(photo[:, 70:295]), heatmaps)
    placed = model.predict(photo, heatmaps, window)
    assert np.allclose(placed.photo_xy, alone.photo_xy + [70, 0])
    assert np.allclose(placed.metres, alone.metres) and np.allclose(placed.front, alone.front)
