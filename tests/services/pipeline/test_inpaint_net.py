import numpy as np

from services.pipeline.inpaint_net import PRIOR, calibrate


def test_calibration_favours_the_classical_fill_sharpens_and_sums_to_one():
    weights = np.array([[0.25, 0.75, 0.0], [0.02, 0.18, 0.8], [1 / 3, 1 / 3, 1 / 3]], np.float32)
    out = calibrate(weights)
    assert np.allclose(out.sum(axis=-1), 1)
    assert out[0].argmax() == 0  # 0.25 counted PRIOR times beats 0.75
    assert out[1].argmax() == 2 and out[1, 2] > weights[1, 2]  # a clear winner gets clearer
    assert out[2, 0] > PRIOR / (PRIOR + 2)  # undecided: the classical fill
    assert np.array_equal(calibrate(np.eye(3, dtype=np.float32)[1:]), np.eye(3, dtype=np.float32)[1:])
