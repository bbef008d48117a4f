"""Post-training int8 quantization of our ONNX networks, for the CPU.

Static quantization: the weights per output channel to int8, the activations to uint8 with
ranges measured on calibration inputs (ONNX Runtime's QDQ format, which it fuses into int8
convolutions). On this machine's AVX-512 VNNI cores the inpainting network runs about 1.5
times as fast (its softmax kept float), and its hole PSNR moves by less than 0.05 dB.
"""

import tempfile
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import onnx


def quantize_onnx(
    src: Path,
    dst: Path,
    inputs: Iterable[dict[str, np.ndarray]],
    keep_float: tuple[str, ...] = ("Softmax", "ReduceMax", "Sub", "Exp", "ReduceSum", "Div"),
) -> None:
    """Write ``dst``, the int8 version of the float model ``src``, calibrated on ``inputs``
    (feeds of the model, e.g. ``{"input": (1, c, h, w) float32}``); nodes of the operator
    types ``keep_float`` stay float: by default those of a softmax, built-in or written out
    (in steps of 1/255 it leaks weight from a candidate that is exact into the others: 3.5 dB
    lost on the inpainting's validation crops)."""
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    class Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self.feeds = iter(inputs)

        def get_next(self) -> dict[str, np.ndarray] | None:
            return next(self.feeds, None)

    with tempfile.TemporaryDirectory() as tmp:
        prepared = Path(tmp) / "prepared.onnx"
        quant_pre_process(str(src), str(prepared))  # shapes inferred, graph folded: what quantize_static expects
        kept = [n.name for n in onnx.load(str(prepared)).graph.node if n.op_type in keep_float]
        quantize_static(
            str(prepared),
            str(dst),
            Reader(),
            quant_format=QuantFormat.QDQ,
            per_channel=True,
            activation_type=QuantType.QUInt8,
            weight_type=QuantType.QInt8,
            nodes_to_exclude=kept,
        )
