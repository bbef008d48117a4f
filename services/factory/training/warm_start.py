"""Start a torch network from an ONNX file it exported, to train it further.

The export folds every batch norm into the convolution before it (weight scaled, a bias added),
so the file holds no batch-norm parameters. :func:`load_folded_onnx` puts the folded
convolution back and gives each batch norm the statistics of its input on calibration photos,
with the scale and shift that make it undo its own normalisation: the network computes what
the file computes (in eval mode exactly, in training mode up to the batch's statistics), and
training goes on from there as from a checkpoint, without the optimiser's state.
"""

from pathlib import Path

import numpy as np
import onnx
import torch
from onnx import numpy_helper
from torch import nn


def _weighted(model: nn.Module) -> list[tuple[nn.Module, nn.BatchNorm2d | None]]:
    """The convolutions and linear layers in registration order (the export's, for a network
    whose forward runs its layers in that order), each with the batch norm that follows it in
    its ``nn.Sequential`` (None for a layer with a bias of its own)."""
    after: dict[nn.Module, nn.BatchNorm2d] = {}
    for module in model.modules():
        if isinstance(module, nn.Sequential):
            children = list(module.children())
            for a, b in zip(children, children[1:], strict=False):
                if isinstance(b, nn.BatchNorm2d):
                    after[a] = b
    return [(m, after.get(m)) for m in model.modules() if isinstance(m, nn.Conv2d | nn.Linear)]


def _onnx_layers(path: Path) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """``(weight, bias)`` of every Conv and Gemm node, in the graph's order."""
    graph = onnx.load(str(path)).graph
    values = {i.name: numpy_helper.to_array(i) for i in graph.initializer}
    layers = []
    for node in graph.node:
        if node.op_type in ("Conv", "Gemm"):
            weight = values[node.input[1]]
            bias = values[node.input[2]] if len(node.input) > 2 else None
            layers.append((weight, bias))
    return layers


def onnx_outputs(path: Path) -> list[str]:
    """The names of the ONNX file's outputs, in order."""
    return [o.name for o in onnx.load(str(path)).graph.output]


def load_folded_onnx(
    model: nn.Module,
    path: Path,
    calibration: torch.Tensor | tuple[torch.Tensor, ...],
    fresh: tuple[nn.Module, ...] = (),
) -> None:
    """Give ``model`` the weights of the ONNX file ``path`` that an identical network exported
    (batch norms folded); ``calibration (n, ...)`` inputs set the batch norms' statistics (a
    tuple of them, one per argument of its forward, for a network of several inputs).
    ``fresh``: layers that the file's network did not have yet (a new head), left as initialised
    with their batch norms.

    Raises ValueError when the file's layers do not match the model's (count or shapes)."""
    layers = _onnx_layers(path)
    weighted = [(layer, norm) for layer, norm in _weighted(model) if layer not in fresh]
    if len(layers) != len(weighted):
        raise ValueError(f"{path} has {len(layers)} Conv/Gemm layers, the model {len(weighted)}")
    norms: list[nn.BatchNorm2d] = []
    with torch.no_grad():
        for k, ((weight, bias), (layer, norm)) in enumerate(zip(layers, weighted, strict=True)):
            if tuple(weight.shape) != tuple(layer.weight.shape):
                raise ValueError(f"layer {k} of {path}: weight {weight.shape}, the model's {tuple(layer.weight.shape)}")
            layer.weight.copy_(torch.from_numpy(weight.copy()))
            b = torch.zeros(weight.shape[0]) if bias is None else torch.from_numpy(bias.copy())
            if norm is None:
                layer.bias.copy_(b)
                continue
            # An identity first (mean 0, var 1 - eps), so the calibration pass computes the file's
            # function; then the statistics it measured, with the scale and shift that undo them.
            norm.running_mean.zero_()
            norm.running_var.fill_(1.0 - norm.eps)
            norm.weight.fill_(1.0)
            norm.bias.copy_(b)
            norms.append(norm)
        sums: dict[nn.BatchNorm2d, list[torch.Tensor]] = {}

        def record(norm: nn.BatchNorm2d, inputs: tuple[torch.Tensor, ...], _: torch.Tensor) -> None:
            x = inputs[0].transpose(0, 1).flatten(1)
            sums.setdefault(norm, []).append(torch.stack([x.mean(1), (x * x).mean(1)]))

        hooks = [norm.register_forward_hook(record) for norm in norms]
        was_training = model.training
        model.eval()
        inputs = calibration if isinstance(calibration, tuple) else (calibration,)
        for batch in zip(*(x.split(16) for x in inputs), strict=True):
            model(*batch)
        for hook in hooks:
            hook.remove()
        for norm in norms:
            mean, square = torch.stack(sums[norm]).mean(0)
            var = (square - mean * mean).clamp_min(0)
            norm.running_mean.copy_(mean)
            norm.running_var.copy_(var)
            norm.weight.copy_(torch.sqrt(var + norm.eps))
            norm.bias.add_(mean)  # the file's bias, set above
        model.train(was_training)
