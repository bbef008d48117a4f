import numpy as np
import pytest
import torch

from services.factory.training.inpaint_net import InpaintNet, blend
from services.factory.training.train_inpaint import batch_of, export_onnx, prepare, selection_loss
from services.pipeline.inpaint_net import InpaintModel


def test_onnx_export_matches_torch_and_keeps_known_pixels(tmp_path):
    torch.manual_seed(0)
    model = InpaintNet(width=8, candidates=3)
    path = tmp_path / "inpaint.onnx"
    assert export_onnx(model, path) < 1e-4
    x = torch.rand(2, 16, 64, 48)
    x[:, -1] = (x[:, -1] > 0.6).float()
    x[:, 3:9] = torch.where(
        x[:, -1:] > 0, x[:, 3:9], x[:, :3].repeat(1, 2, 1, 1)
    )  # known texels: the same in every fill
    with torch.no_grad():
        weights = model(x)
        out = blend(x, weights)
    assert weights.shape == (2, 3, 64, 48)
    assert torch.allclose(weights, torch.full_like(weights, 1 / 3))  # untrained: the mean
    hole = x[:, -1:].expand(-1, 3, -1, -1) > 0
    assert torch.equal(out[~hole], x[:, :3][~hole])
    assert torch.allclose(out[hole], ((x[:, :3] + x[:, 3:6] + x[:, 6:9]) / 3)[hole])


def test_pipeline_inference_fills_holes_of_any_panel_size(tmp_path):
    torch.manual_seed(0)
    path = tmp_path / "inpaint.onnx"
    export_onnx(InpaintNet(width=8), path)
    net = InpaintModel(path)
    panel = np.full((100, 100), -1, np.int16)
    panel[3:61, 5:90] = 0  # not a multiple of 8
    atlas = np.random.default_rng(0).integers(0, 255, (100, 100, 3), dtype=np.uint8)
    holes = np.zeros((100, 100), bool)
    holes[20:40, 30:50] = True
    out = net.inpaint(atlas, holes, panel)
    assert np.array_equal(out[~holes], atlas[~holes])
    assert out.shape == atlas.shape and out.dtype == np.uint8


def test_a_shrunk_network_still_weighs_the_candidates_at_full_resolution(tmp_path):
    """Above the working size the network sees the panel shrunk, but its weights are
    applied to candidates made at full size: a copied check pattern stays exact."""
    torch.manual_seed(0)
    model = InpaintNet(width=8)
    torch.nn.init.constant_(model.d0[-1].bias[:1], 30.0)  # always the first candidate, the offset fill
    path = tmp_path / "inpaint.onnx"
    export_onnx(model, path)
    net = InpaintModel(path)
    yy, xx = np.mgrid[:300, :260]
    crop = np.where((((yy // 6) + (xx // 6)) % 2 == 1)[..., None], (200, 40, 40), (30, 60, 170)).astype(np.uint8)
    hole = np.zeros(crop.shape[:2], bool)
    hole[100:160, 90:150] = True
    damaged = crop.copy()
    damaged[hole] = 0
    for factor in (1, 2):
        assert np.abs(net.fill(damaged, hole, ~hole, factor).astype(int) - crop).max() <= 1, factor


def test_prepare_cuts_the_whole_panel_input():
    atlas = np.zeros((16, 16, 3), np.uint8)
    atlas[:, :8] = 200
    panel = np.zeros((16, 16), np.int16)
    panel[:, 12:] = 1
    holes = np.zeros((16, 16), bool)
    holes[4:8, 4:8] = True
    x = prepare(atlas, holes, panel, 0, (0, 0, 16))
    n = (len(x) - 1) // 5
    assert x.shape == (5 * n + 1, 16, 16) and n > 1 and x[-1].sum() == 16
    assert np.allclose(x[: 3 * n, :, 12:], x[: 3 * n, :, 11:12])  # the other panel takes this one's nearest colours
    assert np.array_equal(prepare(atlas, holes, panel, 0, (4, 4, 12)), x[:, 4:, 4:])  # a crop of the same box's input


def test_selection_loss_teaches_the_nearest_fill_and_ignores_agreement():
    torch.manual_seed(0)
    target = torch.rand(2, 3, 8, 8)
    fills = target.unsqueeze(1).repeat(1, 3, 1, 1, 1)  # (b, n, 3, h, w)
    fills[0, 0, :, :4] += 0.3  # crop 0: fill 0 wrong on the top half, fill 1 below, fill 2 everywhere
    fills[0, 1, :, 4:] += 0.3
    fills[0, 2] += 0.2
    fills[1, 1:] += 0.01 * torch.rand(2, 3, 8, 8)  # crop 1: faint differences only, counted as much
    hole = torch.ones(2, 1, 8, 8)
    inputs = torch.cat([fills.flatten(1, 2), torch.zeros(2, 6, 8, 8), hole], 1)
    best = torch.zeros(2, 8, 8, dtype=torch.long)
    best[0, :4] = 1
    right = torch.nn.functional.one_hot(best, 3).permute(0, 3, 1, 2).float() * 0.97 + 0.01
    wrong = torch.nn.functional.one_hot(2 - best, 3).permute(0, 3, 1, 2).float() * 0.97 + 0.01
    assert selection_loss(right, inputs, target, hole) < 0.05
    assert selection_loss(wrong, inputs, target, hole) > 3
    even = selection_loss(torch.full((2, 3, 8, 8), 1 / 3), inputs, target, hole)
    assert even.item() == pytest.approx(np.log(3), rel=1e-4)
    same = torch.cat([target.repeat(1, 3, 1, 1), torch.zeros(2, 6, 8, 8), hole], 1)  # all agree: nothing to learn
    assert selection_loss(wrong, same, target, hole).item() == 0


def test_batches_turn_the_candidates_and_the_truth_together():
    rng = np.random.default_rng(0)
    target = torch.from_numpy(rng.integers(0, 256, (4, 3, 16, 16), dtype=np.uint8))
    inputs = torch.cat([target, torch.zeros(4, 1, 16, 16, dtype=torch.uint8)], 1)  # fill 0 = the truth
    inputs[:, 3, :4] = 255  # the "hole" channel: the top rows
    cache = {"inputs": inputs, "targets": target, "weights": torch.ones(4, 1, 16, 16, dtype=torch.bool)}
    x, t, w = batch_of(cache, np.array([0, 1, 2, 3]), np.array([0, 1, 5, 7]))
    assert torch.equal(x[:, :3], t) and w.shape == (4, 1, 16, 16)
    assert torch.equal(x[0, 3], inputs[0, 3].float() / 255)
    assert not torch.equal(x[1, 3], x[0, 3]) and x[1, 3].sum() == x[0, 3].sum()  # turned, not lost
    assert torch.equal(t[0], target[0].float() / 255)
