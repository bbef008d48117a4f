"""What the training scripts share: resumable checkpoints and the per-round log."""

import json
from pathlib import Path
from typing import IO

import torch


def save_checkpoint(path: Path, model, opt, sched, **progress) -> None:
    """Model, optimiser and schedule state plus progress counters (``epoch=`` or ``step=``)."""
    torch.save({"model": model.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(), **progress}, path)


def load_checkpoint(path: Path, model, opt, sched) -> dict | None:
    """Restore a checkpoint written by :func:`save_checkpoint`; its progress counters, or
    None when there is none."""
    if not path.exists():
        return None
    state = torch.load(path, weights_only=False)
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
