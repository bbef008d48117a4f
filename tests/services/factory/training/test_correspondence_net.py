import numpy as np
import onnxruntime as ort
import torch

from services.factory.training.correspondence_net import INPUT_HW, OUTPUTS, STRIDE, CorrespondenceNet
from services.factory.training.dense_targets import VALID, X
from services.factory.training.train_correspondence import LANDMARK_MODEL, Samples, export_onnx, losses


def test_onnx_export_matches_torch(tmp_path):
    torch.manual_seed(0)
    model = CorrespondenceNet(width=8)
    path = tmp_path / "net.onnx"
    assert export_onnx(model, path) < 1e-4
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(0)
    cells = (INPUT_HW[0] // STRIDE, INPUT_HW[1] // STRIDE)
    inputs = {"image": rng.random((1, 3, *INPUT_HW), np.float32), "heatmaps": rng.random((1, 22, *cells), np.float32)}
    (dense,) = session.run(None, inputs)
    assert dense.shape == (1, OUTPUTS, *cells)


def test_the_wearer_s_left_stays_on_the_image_s_right_when_mirrored(photos):
    # The canonical view puts X > 0 on the image's right, as a front photo shows the wearer's
    # left. The augmentation mirrors about half the photos and negates X with them.
    train = Samples([photos], train=True, landmarks=LANDMARK_MODEL)
    for epoch in range(3):
        train.epoch = epoch
        for k in range(len(photos)):
            image, heatmaps, maps = train[k]
            assert heatmaps.shape == (22, INPUT_HW[0] // STRIDE, INPUT_HW[1] // STRIDE)
            valid = maps[VALID] > 0
            assert image.shape == (3, *INPUT_HW) and valid.float().mean() > 0.02
            xs = torch.nonzero(valid)[:, 1].float()
            assert xs[maps[X][valid] > 0.1].mean() > xs[maps[X][valid] < -0.1].mean()


def test_the_losses_fall_on_one_batch(photos):
    torch.manual_seed(0)
    model = CorrespondenceNet(width=8)
    val = Samples([photos], train=False, landmarks=LANDMARK_MODEL)
    batch = [torch.stack(t) for t in zip(*(val[k] for k in range(2)), strict=True)]
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = None
    for _ in range(15):
        loss = losses(model, batch)[0]
        first = first if first is not None else loss.item()
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert loss.item() < 0.7 * first
