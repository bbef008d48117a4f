import numpy as np
import pytest
import torch

from services.factory.inpaint_net import InpaintNet, blend
from services.factory.train_inpaint import LOSS_FLOOR, export_onnx, loss_fn, prepare
from services.pipeline.inpaint_net import InpaintModel


def test_onnx_export_matches_torch_and_keeps_known_pixels(tmp_path):
    torch.manual_seed(0)
    model = InpaintNet(width=8)
    path = tmp_path / "inpaint.onnx"
    assert export_onnx(model, path) < 1e-4
    x = torch.rand(2, 7, 64, 48)
    x[:, 6] = (x[:, 6] > 0.6).float()
    with torch.no_grad():
        alpha, residual = model(x)
        out = blend(x, alpha, residual)
    assert alpha.shape == (2, 1, 64, 48) and residual.shape == (2, 3, 64, 48)
    assert torch.allclose(alpha, torch.full_like(alpha, 0.5)) and not residual.any()  # untrained: the mean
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
    export_onnx(InpaintNet(width=8), path)  # untrained: alpha 0.5 everywhere, no residual
    net = InpaintModel(path)
    yy, xx = np.mgrid[:300, :260]
    crop = np.where((((yy // 6) + (xx // 6)) % 2 == 1)[..., None], (200, 40, 40), (30, 60, 170)).astype(np.uint8)
    hole = np.zeros(crop.shape[:2], bool)
    hole[100:160, 90:150] = True
    full, shrunk = (net.fill(crop, hole, ~hole, factor) for factor in (1, 2))
    assert np.abs(full.astype(int) - shrunk).max() <= 1


def test_prepare_and_loss():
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
    t = torch.rand(1, 3, 16, 16)
    hole = torch.zeros(1, 1, 16, 16)
    hole[..., 4:8, 4:8] = 1
    assert loss_fn(t, t, hole).item() == 0
    assert loss_fn(t * 0, t, hole).item() > loss_fn(t * 0.9, t, hole).item() > 0
    # Minus the hole PSNR (natural log of the MSE): floored for a perfect fill, higher when worse.
    assert loss_fn(t, t, hole, psnr_loss=True).item() == pytest.approx(np.log(LOSS_FLOOR))
    assert loss_fn(t * 0, t, hole, psnr_loss=True).item() > loss_fn(t * 0.9, t, hole, psnr_loss=True).item()
    assert loss_fn(t * 0, t, torch.zeros_like(hole), psnr_loss=True).item() == 0  # no holes, nothing to learn
