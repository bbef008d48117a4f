from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from onnx import TensorProto, helper, numpy_helper

from services.factory.training.weight_average import average_onnx


def _linear(path: Path, weight: np.ndarray, bias: np.ndarray) -> Path:
    """A one-layer ONNX network ``y = x @ weight.T + bias`` of ``weight (m, n)``, ``bias (m,)``."""
    m, n = weight.shape
    graph = helper.make_graph(
        [helper.make_node("Gemm", ["x", "w", "b"], ["y"], transB=1)],
        "linear",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, n])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, m])],
        [numpy_helper.from_array(v.astype(np.float32), name) for name, v in (("w", weight), ("b", bias))],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8)
    onnx.save(model, str(path))
    return path


def _weights(path: Path) -> dict[str, np.ndarray]:
    return {i.name: numpy_helper.to_array(i) for i in onnx.load(str(path)).graph.initializer}


@pytest.fixture
def pair(tmp_path: Path) -> tuple[Path, Path]:
    rng = np.random.default_rng(0)
    a = _linear(tmp_path / "a.onnx", rng.normal(size=(3, 4)), rng.normal(size=3))
    b = _linear(tmp_path / "b.onnx", rng.normal(size=(3, 4)), rng.normal(size=3))
    return a, b


def test_the_average_is_the_weighted_mean_of_every_weight(pair: tuple[Path, Path], tmp_path: Path) -> None:
    a, b = pair
    out = tmp_path / "soup.onnx"
    average_onnx([a, b], [3.0, 1.0], out)  # normalised to 0.75 / 0.25
    wa, wb, got = _weights(a), _weights(b), _weights(out)
    for name in ("w", "b"):
        np.testing.assert_allclose(got[name], 0.75 * wa[name] + 0.25 * wb[name], rtol=1e-6)
    # A linear network: the average's output is the average of the outputs.
    x = {"x": np.ones((1, 4), np.float32)}
    ya, yb, y = (ort.InferenceSession(str(p)).run(None, x)[0] for p in (a, b, out))
    np.testing.assert_allclose(y, 0.75 * ya + 0.25 * yb, rtol=1e-5, atol=1e-6)


def test_all_weight_on_one_file_gives_that_file(pair: tuple[Path, Path], tmp_path: Path) -> None:
    a, b = pair
    average_onnx([a, b], [0.0, 1.0], tmp_path / "b2.onnx")
    for name, value in _weights(b).items():
        np.testing.assert_array_equal(_weights(tmp_path / "b2.onnx")[name], value)


def test_files_of_another_network_are_refused(pair: tuple[Path, Path], tmp_path: Path) -> None:
    a, _ = pair
    wider = _linear(tmp_path / "wider.onnx", np.zeros((5, 4)), np.zeros(5))
    with pytest.raises(ValueError, match="wider.onnx is not the network"):
        average_onnx([a, wider], [1.0, 1.0], tmp_path / "out.onnx")


@pytest.mark.parametrize(
    ("count", "weights", "message"),
    [(1, [1.0], "at least two"), (2, [1.0], "1 weights for 2 files"), (2, [1.0, -0.5], "≥ 0"), (2, [0.0, 0.0], "≥ 0")],
)
def test_bad_arguments_are_refused(pair, tmp_path: Path, count: int, weights: list[float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        average_onnx(list(pair[:count]), weights, tmp_path / "out.onnx")
    assert not (tmp_path / "out.onnx").exists()
