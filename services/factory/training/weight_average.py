"""Average the weights of ONNX files of one network, fine-tuned from a common start.

``python -m services.factory.training.weight_average --model models/landmarks.onnx
--model build/candidate/finetuned.onnx [--weight 1 --weight 1] --out build/candidate/landmarks.onnx``
(``make finetune-landmarks`` runs it on each fine-tune before the gate).

A fine-tune on a new synthetic world gains on what that world adds and loses some of what the
network it started from did well. The weights on the straight line between the two networks
(fine-tunes of one start stay in its basin) often keep most of both: the robust fine-tuning of
Wortsman et al., "Robust fine-tuning of zero-shot models" (CVPR 2022). Our exports fold batch
norms into the convolutions, so the files hold only convolution and linear weights, and the
average is taken on those: each layer's affine map is the weighted mean of the files'.
"""

import argparse
from pathlib import Path

import numpy as np
import onnx
from onnx import numpy_helper


def _initializers(model: onnx.ModelProto) -> dict[str, np.ndarray]:
    return {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}


def _structure(model: onnx.ModelProto) -> list[tuple]:
    """What must match for weights to be averaged: the nodes (operators, wiring, attributes,
    constants), with the initializers' names, shapes and types."""
    graph = model.graph
    nodes = [
        (n.op_type, tuple(n.input), tuple(n.output), tuple(a.SerializeToString() for a in n.attribute))
        for n in graph.node
    ]
    weights = [(i.name, tuple(i.dims), i.data_type) for i in graph.initializer]
    return nodes + weights


def average_onnx(paths: list[Path], weights: list[float], out: Path) -> None:
    """Write ``out``: the graph of ``paths[0]`` with every float initializer the weighted mean
    ``sum_k weights[k] * paths[k]``; ``weights`` (one per path, each ≥ 0) are normalised to sum 1.

    Raises ValueError for fewer than two files, a weight count or value that does not fit, or
    files that are not one network (another graph, other initializer names or shapes)."""
    if len(paths) < 2:
        raise ValueError(f"averaging needs at least two files, got {len(paths)}")
    if len(weights) != len(paths):
        raise ValueError(f"{len(weights)} weights for {len(paths)} files")
    w = np.asarray(weights, dtype=np.float64)
    if np.any(w < 0) or w.sum() <= 0:
        raise ValueError(f"weights must be ≥ 0 and not all 0, got {weights}")
    w = w / w.sum()
    models = [onnx.load(str(p)) for p in paths]
    first = _structure(models[0])
    for path, model in zip(paths[1:], models[1:], strict=True):
        if _structure(model) != first:
            raise ValueError(f"{path} is not the network of {paths[0]} (graph or initializers differ)")
    values = [_initializers(m) for m in models]
    base = models[0]
    for init in base.graph.initializer:
        ref = values[0][init.name]
        if not np.issubdtype(ref.dtype, np.floating):
            continue
        mean = sum(wk * v[init.name].astype(np.float64) for wk, v in zip(w, values, strict=True))
        init.CopyFrom(numpy_helper.from_array(mean.astype(ref.dtype), init.name))
    out.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(base, str(out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, action="append", required=True, help="an ONNX file (two or more)")
    parser.add_argument("--weight", type=float, action="append", help="one per --model (default: equal)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    weights = args.weight or [1.0] * len(args.model)
    try:
        average_onnx(args.model, weights, args.out)
    except ValueError as error:  # a clear message, not a traceback
        parser.error(str(error))
    print(f"wrote {args.out}: " + ", ".join(f"{w:g} × {p}" for w, p in zip(weights, args.model, strict=True)))


if __name__ == "__main__":
    main()
