import numpy as np

from services.pipeline import inpaint_net
from services.pipeline.candidates import candidate_fills
from services.pipeline.inpaint_net import PRIOR, calibrate


def test_calibration_favours_the_classical_fill_sharpens_and_sums_to_one():
    weights = np.array([[0.25, 0.75, 0.0], [0.02, 0.18, 0.8], [1 / 3, 1 / 3, 1 / 3]], np.float32)
    out = calibrate(weights)
    assert np.allclose(out.sum(axis=-1), 1)
    assert out[0].argmax() == 0  # 0.25 counted PRIOR times beats 0.75
    assert out[1].argmax() == 2 and out[1, 2] > weights[1, 2]  # a clear winner gets clearer
    assert out[2, 0] > PRIOR / (PRIOR + 2)  # undecided: the classical fill
    assert np.array_equal(calibrate(np.eye(3, dtype=np.float32)[1:]), np.eye(3, dtype=np.float32)[1:])


def test_a_large_crop_makes_only_the_weighted_candidates_and_copies_exactly(tmp_path, monkeypatch):
    """At half size an untrained network weighs all candidates alike; calibrated, only the
    offset fill keeps weight, so only it is made at full size: the exact copy of checks."""
    from services.factory.training.inpaint_net import InpaintNet
    from services.factory.training.train_inpaint import export_onnx
    from tests.support.textures import blob_hole, checks

    export_onnx(InpaintNet(width=8), tmp_path / "inpaint.onnx")
    model = inpaint_net.InpaintModel(tmp_path / "inpaint.onnx")
    image = checks((600, 560), period=18)
    hole = blob_hole(image.shape[:2], (280, 300), 70)
    damaged = image.copy()
    damaged[hole] = 0
    made = []
    monkeypatch.setattr(
        inpaint_net, "candidate_fills", lambda *a, keep, **k: made.append(keep) or candidate_fills(*a, keep=keep, **k)
    )
    assert np.array_equal(model.fill(damaged, hole, ~hole, factor=2), image)
    assert made[0].tolist() == [True] + [False] * 5
    monkeypatch.setattr(inpaint_net, "MIN_WEIGHT", 0.0)  # all six made and blended: nearly the same
    blended = model.fill(damaged, hole, ~hole, factor=2)
    assert made[1].all() and np.abs(blended.astype(int) - image).mean() < 1.0


def test_calibration_lowers_the_candidates_that_fail_on_the_ring():
    weights = np.full((2, 3), 1 / 3, np.float32)
    ring = np.array([50.0, 0.0, 400.0])  # candidate 1 exact on the ring, 2 far off
    out = calibrate(weights, ring)
    assert np.allclose(out.sum(axis=-1), 1) and (out[:, 1] > out[:, 0]).all() and (out[:, 2] < 1e-6).all()
    assert np.allclose(calibrate(weights, np.zeros(3)), calibrate(weights))  # alike on the ring: no change
