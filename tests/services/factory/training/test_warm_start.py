"""A network started from its own ONNX export computes what the file computes."""

import numpy as np
import onnxruntime as ort
import pytest
import torch

from services.factory.training.checkpoints import export_onnx as write_onnx
from services.factory.training.landmark_net import INPUT_HW, LandmarkNet
from services.factory.training.train_landmarks import export_onnx
from services.factory.training.warm_start import load_folded_onnx


def trained_export(tmp_path):
    """A width-8 network whose batch norms hold statistics of their own (a few training-mode
    passes), exported with them folded."""
    torch.manual_seed(0)
    model = LandmarkNet(width=8)
    with torch.no_grad():
        for _ in range(3):
            model(torch.rand(4, 3, *INPUT_HW) * 0.6 + 0.2)
    path = tmp_path / "net.onnx"
    export_onnx(model, path)
    return path


def test_the_started_network_matches_the_file_and_keeps_training(tmp_path):
    path = trained_export(tmp_path)
    torch.manual_seed(1)
    fresh = LandmarkNet(width=8)
    load_folded_onnx(fresh, path, torch.rand(8, 3, *INPUT_HW))
    assert fresh.training  # the mode it came in
    image = np.random.default_rng(2).random((1, 3, *INPUT_HW), np.float32)
    want = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"image": image})
    fresh.eval()
    with torch.no_grad():
        got = fresh(torch.from_numpy(image))
    for a, b in zip(want, got, strict=True):
        np.testing.assert_allclose(b.numpy(), a, atol=1e-4)
    # The batch norms hold the calibration's statistics, not an identity.
    norm = fresh.stem[1]
    assert not torch.allclose(norm.running_var, torch.ones_like(norm.running_var), atol=1e-2)


def test_a_file_of_another_width_is_refused(tmp_path):
    path = trained_export(tmp_path)
    with pytest.raises(ValueError, match="weight"):
        load_folded_onnx(LandmarkNet(width=16), path, torch.rand(2, 3, *INPUT_HW))


def test_a_head_the_file_lacks_starts_fresh(tmp_path):
    torch.manual_seed(0)
    old = LandmarkNet(width=8)
    old.present_features, old.present_logits = torch.nn.Identity(), torch.nn.Identity()
    with torch.no_grad():  # batch norms with statistics of their own, as in trained_export
        for _ in range(3):
            old(torch.rand(4, 3, *INPUT_HW) * 0.6 + 0.2)

    class BeforePresence(torch.nn.Module):  # the network as it was exported before the head
        def __init__(self) -> None:
            super().__init__()
            self.net = old

        def forward(self, image):
            return self.net(image)[:3]

    path = tmp_path / "old.onnx"
    write_onnx(BeforePresence(), {"image": torch.rand(1, 3, *INPUT_HW)}, path, ["heatmaps", "parse", "types"])
    new = LandmarkNet(width=8)
    with pytest.raises(ValueError, match="Conv/Gemm layers"):
        load_folded_onnx(new, path, torch.rand(2, 3, *INPUT_HW))
    head = [m for m in new.present_features.modules() if isinstance(m, torch.nn.Conv2d)]
    load_folded_onnx(new, path, torch.rand(2, 3, *INPUT_HW), fresh=(*head, new.present_logits))
    image = np.random.default_rng(2).random((1, 3, *INPUT_HW), np.float32)
    want = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"image": image})
    new.eval()
    with torch.no_grad():
        got = new(torch.from_numpy(image))
    for a, b in zip(want[:3], got[:3], strict=True):
        np.testing.assert_allclose(b.numpy(), a, atol=1e-4)
    assert got[3].shape == (1, 2)


def test_a_network_of_two_inputs_is_calibrated_with_both(tmp_path):
    from services.factory.training.correspondence_net import STRIDE, CorrespondenceNet
    from services.factory.training.train_correspondence import export_onnx as export_dense

    torch.manual_seed(0)
    heatmaps_hw = (INPUT_HW[0] // STRIDE, INPUT_HW[1] // STRIDE)
    model = CorrespondenceNet(width=8)
    with torch.no_grad():
        for _ in range(3):
            model(torch.rand(4, 3, *INPUT_HW) * 0.6 + 0.2, torch.rand(4, 22, *heatmaps_hw))
    path = tmp_path / "dense.onnx"
    export_dense(model, path)
    fresh = CorrespondenceNet(width=8)
    load_folded_onnx(fresh, path, (torch.rand(8, 3, *INPUT_HW), torch.rand(8, 22, *heatmaps_hw)))
    rng = np.random.default_rng(2)
    feed = {
        "image": rng.random((1, 3, *INPUT_HW), np.float32),
        "heatmaps": rng.random((1, 22, *heatmaps_hw), np.float32),
    }
    (want,) = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, feed)
    fresh.eval()
    with torch.no_grad():
        got = fresh(*(torch.from_numpy(v) for v in feed.values()))
    np.testing.assert_allclose(got.numpy(), want, atol=1e-4)
