import numpy as np
import onnxruntime as ort
import torch

from api_schemas.garments import Category
from services.factory.training.landmark_net import CLASSES, INPUT_HW, LANDMARKS, STRIDE, TYPES, LandmarkNet
from services.factory.training.train_landmarks import (
    GARMENT_CROP_ZOOM,
    absent_peak_loss,
    augment,
    export_onnx,
    flip_combined,
    garment_frame,
    heatmap_targets,
    parse_loss,
    soft_argmax,
    type_loss,
    type_targets,
)
from services.pipeline.landmarks import CHANNELS, LETTERBOX_FILL, decode_heatmaps


def test_onnx_export_matches_torch_on_a_batch(tmp_path):
    torch.manual_seed(0)
    model = LandmarkNet(width=8)
    path = tmp_path / "net.onnx"
    assert export_onnx(model, path) < 1e-4
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    heat, parse, types, present = session.run(
        None, {"image": np.random.default_rng(0).random((1, 3, *INPUT_HW), np.float32)}
    )
    assert heat.shape == (1, LANDMARKS, INPUT_HW[0] // STRIDE, INPUT_HW[1] // STRIDE)
    assert parse.shape == (1, CLASSES, INPUT_HW[0] // STRIDE, INPUT_HW[1] // STRIDE)
    assert types.shape == (1, TYPES) and present.shape == (1, len(Category))


def test_heatmap_targets_decode_back_to_their_points():
    rng = np.random.default_rng(1)
    pts = np.column_stack(
        [
            rng.uniform(8, INPUT_HW[1] - 8, LANDMARKS),
            rng.uniform(8, INPUT_HW[0] - 8, LANDMARKS),
            np.full(LANDMARKS, 2.0),
        ]
    )
    xy, peak = decode_heatmaps(heatmap_targets(pts), STRIDE)
    # Sub-pixel (input pixels); the sharp soft-argmax pulls a raw target peak a little towards
    # its cell centre, which training absorbs, as it trains through the same soft-argmax.
    assert np.abs(xy - pts[:, :2]).max() < 0.6
    assert np.allclose(flip_combined(flip_combined(pts, INPUT_HW[1]), INPUT_HW[1]), pts)


def test_soft_argmax_finds_the_target_peaks():
    rng = np.random.default_rng(2)
    pts = np.column_stack(
        [
            rng.uniform(16, INPUT_HW[1] - 16, LANDMARKS),
            rng.uniform(16, INPUT_HW[0] - 16, LANDMARKS),
            np.full(LANDMARKS, 2.0),
        ]
    )
    heat = torch.from_numpy(heatmap_targets(pts))[None]
    assert np.abs(soft_argmax(heat)[0].numpy() * STRIDE - pts[:, :2]).max() < 1.0  # input pixels


def test_pipeline_decoding_is_the_training_soft_argmax():
    rng = np.random.default_rng(3)
    heat = rng.random((LANDMARKS, INPUT_HW[0] // STRIDE, INPUT_HW[1] // STRIDE)).astype(np.float32) ** 4
    xy, _ = decode_heatmaps(heat, STRIDE)
    assert np.allclose(xy, soft_argmax(torch.from_numpy(heat)[None])[0].numpy() * STRIDE, atol=1e-3)


def test_type_targets_index_each_category_s_types():
    assert type_targets({"landmarks": {"tank_top": [], "shorts": []}}).tolist() == [2, 1]
    assert type_targets({"landmarks": {"long_sleeve": []}}).tolist() == [1, -1]
    assert type_targets({"landmarks": {}}).tolist() == [-1, -1]  # a dress: nothing to learn a type from


def test_the_type_loss_skips_categories_without_a_target():
    logits = torch.zeros(3, TYPES)
    logits[0, 2] = logits[1, 0] = 8.0  # sure: a tank top, then a T-shirt
    targets = torch.tensor([[2, -1], [0, -1], [-1, -1]])
    assert type_loss(logits, targets).item() < 0.01  # right, and no bottoms to be wrong about
    assert type_loss(logits, torch.tensor([[0, -1], [0, -1], [-1, -1]])).item() > 3.0
    assert type_loss(logits, torch.full((3, 2), -1)).item() == 0.0


def test_parse_loss_costs_a_target_called_other_more_than_the_reverse():
    seg = torch.zeros(1, *INPUT_HW, dtype=torch.long)
    seg[:, : INPUT_HW[0] // 2] = 1  # top above, background below
    cells = (1, CLASSES, INPUT_HW[0] // STRIDE, INPUT_HW[1] // STRIDE)
    plain = torch.zeros(cells)
    uniform = torch.tensor(-2.0 * np.log(5 / 6), dtype=torch.float32)  # p(other) = 1/6 on every target pixel
    assert torch.isclose(parse_loss(plain, seg, 2.0) - parse_loss(plain, seg), uniform)
    # Wrong by the same margin either way: top called other, or background called other.
    top_as_other, background_as_other = torch.zeros(cells), torch.zeros(cells)
    top_as_other[:, 5, : cells[2] // 2] = 3.0
    background_as_other[:, 5, cells[2] // 2 :] = 3.0
    assert torch.isclose(parse_loss(top_as_other, seg), parse_loss(background_as_other, seg), rtol=1e-3)
    assert parse_loss(top_as_other, seg, 1.0) > parse_loss(background_as_other, seg, 1.0) + 0.5
    # No target pixel: the cross-entropy alone.
    assert parse_loss(plain, torch.zeros_like(seg), 1.0) == parse_loss(plain, torch.zeros_like(seg))


def test_absent_peak_loss_costs_the_peaks_of_categories_without_a_target_only():
    h, w = INPUT_HW[0] // STRIDE, INPUT_HW[1] // STRIDE
    heat = torch.zeros(2, LANDMARKS, h, w)
    heat[:, CHANNELS[Category.top], 3, 4] = 0.5  # a top's peaks in both photos
    heat[:, CHANNELS[Category.bottom], 5, 6] = 0.8  # and a bottom's
    top_only = torch.tensor([[1, -1], [1, -1]])  # no bottom: its peaks of 0.8 cost 0.64
    assert torch.isclose(absent_peak_loss(heat, top_only), torch.tensor(0.64))
    dress = torch.tensor([[-1, -1], [1, 0]])  # a dress (no target), then a top and a bottom
    n_top, n_bottom = (len(range(LANDMARKS)[CHANNELS[c]]) for c in (Category.top, Category.bottom))
    expected = (n_top * 0.25 + n_bottom * 0.64) / (n_top + n_bottom)
    assert torch.isclose(absent_peak_loss(heat, dress), torch.tensor(expected))
    assert absent_peak_loss(heat, torch.tensor([[0, 1], [2, 0]])) == 0  # everything has its target


def _full_body_photo():
    """A 192x256 photo: a top's points in its upper half, a bottom's in its lower half."""
    H, W = INPUT_HW
    image = np.full((H, W, 3), 90, np.uint8)
    seg = np.zeros((H, W), np.uint8)
    seg[40:230, 60:130] = 1
    points = np.zeros((LANDMARKS, 3))
    rng = np.random.default_rng(0)
    top, bottom = CHANNELS[Category.top], CHANNELS[Category.bottom]
    points[top, :2] = rng.uniform([60, 30], [130, 120], (top.stop - top.start, 2))
    points[bottom, :2] = rng.uniform([70, 125], [120, 240], (bottom.stop - bottom.start, 2))
    points[:, 2] = 2
    return image, seg, points


def test_a_garment_frame_holds_one_garment_zoomed_in_and_square_photos_get_white_bands():
    H, W = INPUT_HW
    band = (H - W) // 2
    image, seg, points = _full_body_photo()
    zooms = [garment_frame(points, np.random.default_rng(k), (H, W))[1] for k in range(40)]
    assert min(zooms) > 1.0 and max(zooms) <= GARMENT_CROP_ZOOM and max(zooms) > 1.3
    banded = []
    for k in range(40):
        a = augment(image.copy(), seg.copy(), points, np.random.default_rng(k), garment_crops=1.0)
        # every point of the framed garment stays in view (3-20 % margins, +-5 degrees)
        assert any((a.points[CHANNELS[c], 2] > 0).all() for c in (Category.top, Category.bottom))
        rows = np.r_[0:band, H - band : H]
        banded.append(bool((a.image[rows] == LETTERBOX_FILL).all()))
        if banded[-1]:
            assert (a.segmentation[rows] == 0).all()
            visible = a.points[a.points[:, 2] > 0, 1]
            assert ((visible >= band) & (visible < H - band)).all()
    assert 0.25 < np.mean(banded) < 0.75


def test_augment_without_garment_crops_is_unchanged_by_the_option():
    image, seg, points = _full_body_photo()
    plain = augment(image.copy(), seg.copy(), points, np.random.default_rng(5))
    off = augment(image.copy(), seg.copy(), points, np.random.default_rng(5), garment_crops=0.0)
    assert np.array_equal(plain.image, off.image) and np.array_equal(plain.points, off.points)
