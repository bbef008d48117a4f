import numpy as np
import pytest
import torch

from services.factory.inpaint_net import InpaintNet, blend
from services.factory.train_inpaint import export_onnx, prepare, selection_loss
from services.pipeline.inpaint_net import InpaintModel


def test_onnx_export_matches_torch_and_keeps_known_pixels(tmp_path):
    torch.manual_seed(0)
    model = InpaintNet(width=8)
    path = tmp_path / "inpaint.onnx"
    assert export_onnx(model, path) < 1e-4
    x = torch.rand(2, 7, 64, 48)
    x[:, 6] = (x[:, 6] > 0.6).float()
    with torch.no_grad():
        alpha = model(x)
        out = blend(x, alpha)
    assert alpha.shape == (2, 1, 64, 48)
    assert torch.allclose(alpha, torch.full_like(alpha, 0.5))  # untrained: the mean
    hole = x[:, 6:7].expand(-1, 3, -1, -1) > 0
    assert torch.equal(out[~hole], x[:, :3][~hole])
    assert torch.allclose(out[hole], ((x[:, :3] + x[:, 3:6]) / 2)[hole])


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


def test_a_shrunk_network_still_blends_the_candidates_at_full_resolution(tmp_path):
    """Above the working size the network sees the panel shrunk, but its weights are
    applied to the full-resolution candidates: a copied check pattern stays sharp."""
    torch.manual_seed(0)
    path = tmp_path / "inpaint.onnx"
    export_onnx(InpaintNet(width=8), path)  # untrained: alpha 0.5 everywhere
    net = InpaintModel(path)
    yy, xx = np.mgrid[:300, :260]
    crop = np.where((((yy // 6) + (xx // 6)) % 2 == 1)[..., None], (200, 40, 40), (30, 60, 170)).astype(np.uint8)
    hole = np.zeros(crop.shape[:2], bool)
    hole[100:160, 90:150] = True
    full, shrunk = (net.fill(crop, hole, ~hole, factor) for factor in (1, 2))
    assert np.abs(full.astype(int) - shrunk).max() <= 1


def test_prepare_cuts_the_whole_panel_input():
    atlas = np.zeros((16, 16, 3), np.uint8)
    atlas[:, :8] = 200
    panel = np.zeros((16, 16), np.int16)
    panel[:, 12:] = 1
    holes = np.zeros((16, 16), bool)
    holes[4:8, 4:8] = True
    x = prepare(atlas, holes, panel, 0, (0, 0, 16))
    assert x.shape == (16, 16, 7) and x[..., 6].sum() == 16
    assert np.allclose(x[:, 12:, :6], x[:, 11:12, :6])  # the other panel takes this one's nearest colours
    assert np.array_equal(prepare(atlas, holes, panel, 0, (4, 4, 8)), x[4:12, 4:12])  # a crop of the panel's input


def test_selection_loss_teaches_the_nearer_fill_and_ignores_agreement():
    torch.manual_seed(0)
    target = torch.rand(2, 3, 8, 8)
    copy, diffused = target.clone(), target.clone()
    copy[0, :, :4] += 0.3  # crop 0: the copy is wrong on the top half, diffusion right
    diffused[0, :, 4:] += 0.3  # and the other way round below
    diffused[1] += 0.01 * torch.rand(3, 8, 8)  # crop 1: a faint difference only, counted as much
    hole = torch.ones(2, 1, 8, 8)
    inputs = torch.cat([copy, diffused, hole], 1)
    right = torch.ones(2, 1, 8, 8)
    right[0, :, :4] = 0
    wrong = 1 - right
    assert selection_loss(right * 0.98 + 0.01, inputs, target, hole) < 0.05
    assert selection_loss(wrong * 0.98 + 0.01, inputs, target, hole) > 3
    half = selection_loss(torch.full_like(right, 0.5), inputs, target, hole)
    assert half.item() == pytest.approx(np.log(2), rel=1e-4)
    same = torch.cat([target, target, hole], 1)  # the fills agree: nothing to learn
    assert selection_loss(wrong, same, target, hole).item() == 0
