import numpy as np
import pytest
import torch

from services.factory.inpaint_net import InpaintNet
from services.factory.train_inpaint import LOSS_FLOOR, export_onnx, loss_fn, prepare
from services.pipeline.inpaint_net import InpaintModel


def test_onnx_export_matches_torch_and_keeps_known_pixels(tmp_path):
    torch.manual_seed(0)
    model = InpaintNet(width=8)
    path = tmp_path / "inpaint.onnx"
    assert export_onnx(model, path) < 1e-4
    x = torch.rand(2, 4, 64, 48)
    x[:, 3] = (x[:, 3] > 0.6).float()
    with torch.no_grad():
        out = model(x)
    known = x[:, 3:4].expand(-1, 3, -1, -1) == 0
    assert torch.equal(out[known], x[:, :3][known])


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


def test_prepare_and_loss():
    atlas = np.zeros((16, 16, 3), np.uint8)
    atlas[:, :8] = 200
    panel = np.zeros((16, 16), np.int16)
    panel[:, 12:] = 1
    holes = np.zeros((16, 16), bool)
    holes[4:8, 4:8] = True
    x = prepare(atlas, holes, panel, 0)
    assert x.shape == (16, 16, 4) and x[..., 3].sum() == 16
    assert np.allclose(x[:, 12:, :3], x[:, 11:12, :3])  # the other panel takes this one's nearest colours
    t = torch.rand(1, 3, 16, 16)
    hole = torch.zeros(1, 1, 16, 16)
    hole[..., 4:8, 4:8] = 1
    assert loss_fn(t, t, hole).item() == 0
    assert loss_fn(t * 0, t, hole).item() > loss_fn(t * 0.9, t, hole).item() > 0
    # Minus the hole PSNR (natural log of the MSE): floored for a perfect fill, higher when worse.
    assert loss_fn(t, t, hole, psnr_loss=True).item() == pytest.approx(np.log(LOSS_FLOOR))
    assert loss_fn(t * 0, t, hole, psnr_loss=True).item() > loss_fn(t * 0.9, t, hole, psnr_loss=True).item()
    assert loss_fn(t * 0, t, torch.zeros_like(hole), psnr_loss=True).item() == 0  # no holes, nothing to learn
