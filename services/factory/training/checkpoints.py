"""What the training scripts share: their common options and data loaders, resumable
checkpoints, the per-round log and the ONNX export."""

import argparse
import hashlib
import json
from pathlib import Path
from typing import IO

import torch


def save_checkpoint(path: Path, model, opt, sched, **progress) -> None:
    """Model, optimiser and schedule state plus progress counters (``epoch=`` or ``step=``)."""
    torch.save({"model": model.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(), **progress}, path)


def run_id(**settings: object) -> str:
    """A short digest of what a training run is (its data and settings), for its checkpoints."""
    return hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()[:16]


def load_checkpoint(path: Path, model, opt, sched, run: str | None = None) -> dict | None:
    """Restore a checkpoint written by :func:`save_checkpoint`; its progress counters, or
    None when there is none.

    With ``run`` (:func:`run_id`), a checkpoint of another run (new data, other settings) is
    not resumed: it and the log beside it are renamed ``*.stale`` and training starts afresh.
    """
    if not path.exists():
        return None
    state = torch.load(path, weights_only=False)
    if run is not None and state.get("run") != run:
        print(f"{path} is of another run ({state.get('run')}, this is {run}): starting afresh")
        for old in (path, path.parent / "log.jsonl"):
            if old.exists():
                old.replace(old.with_name(old.name + ".stale"))
        return None
    model.load_state_dict(state.pop("model"))
    opt.load_state_dict(state.pop("opt"))
    sched.load_state_dict(state.pop("sched"))
    return state


def log_entry(log: IO[str], entry: dict) -> None:
    """One JSON line, printed and appended to the training log."""
    line = json.dumps(entry)
    print(line, flush=True)
    log.write(line + "\n")
    log.flush()


def resume_epoch(work: Path, model, opt, sched, splits: list, settings: dict) -> tuple[int, str]:
    """The first epoch to train and the run's id: after the checkpoint in ``work`` when it is of
    this run (the same ``splits``, dataset splits with ``dir`` and ``meta``, and ``settings``)."""
    run = run_id(splits=[(str(d.dir), d.meta, (d.dir / "samples.jsonl").stat().st_size) for d in splits], **settings)
    progress = load_checkpoint(work / "checkpoint.pt", model, opt, sched, run)
    if progress is None:
        return 0, run
    print(f"resumed after epoch {progress['epoch']}")
    return progress["epoch"] + 1, run


def export_onnx(model, inputs: dict, path: Path, output_names: list[str], **export_args) -> float:
    """Write ``model`` to ``path`` as ONNX and return the largest difference between its outputs
    and torch's on ``inputs`` (name -> example tensor, in the order of ``forward``'s arguments)."""
    import numpy as np
    import onnxruntime as ort

    model.eval()
    examples = tuple(inputs.values())
    torch.onnx.export(
        model,
        examples,
        str(path),
        input_names=list(inputs),
        output_names=output_names,
        opset_version=17,
        dynamo=False,
        **export_args,
    )
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    with torch.no_grad():
        ref = model(*examples)
    ref = [ref] if isinstance(ref, torch.Tensor) else list(ref)
    got = session.run(None, {k: v.numpy() for k, v in inputs.items()})
    return float(max(np.abs(a.numpy() - b).max() for a, b in zip(ref, got, strict=True)))


def photo_arguments(parser: argparse.ArgumentParser, out: str, work: str, epochs: int) -> None:
    """The options of the trainers on synthetic photos: data, validation, output, work folder,
    epochs, batch, learning rate, network width, threads."""
    parser.add_argument("--data", action="append", required=True, help="dataset dir with a train split")
    parser.add_argument("--val", required=True, help="dataset dir with a val split")
    parser.add_argument("--out", default=out)
    parser.add_argument("--work", default=work)
    parser.add_argument("--epochs", type=int, default=epochs)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--width", type=int, default=16)
    parser.add_argument("--threads", type=int, default=2)


def photo_loaders(train, val, batch: int) -> tuple:
    """The shuffled training loader (seeded, whole batches) and the validation loader, one
    worker process each: the other core trains."""
    loader = torch.utils.data.DataLoader(
        train, batch_size=batch, shuffle=True, num_workers=1, generator=torch.Generator().manual_seed(0), drop_last=True
    )
    return loader, torch.utils.data.DataLoader(val, batch_size=32, num_workers=1)
