"""The ONNX Runtime sessions of the pipeline's networks: CPU, sequential, a given thread count."""

from pathlib import Path
from typing import Any


def cpu_session(path: Path | str, threads: int = 1) -> Any:
    """An ``onnxruntime.InferenceSession`` of ``path`` on ``threads`` intra-op threads (one
    inter-op thread: the graphs are chains), every graph optimization on."""
    import onnxruntime as ort  # the gateway never imports the modules that call this

    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
