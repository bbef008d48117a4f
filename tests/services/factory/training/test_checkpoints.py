"""Checkpoints resume their own run only: new data or settings start afresh, the old files kept."""

import io
import json

import torch

from services.factory.training.checkpoints import load_checkpoint, log_entry, run_id, save_checkpoint


def parts():
    model = torch.nn.Linear(3, 2)
    opt = torch.optim.SGD(model.parameters(), lr=0.1)
    return model, opt, torch.optim.lr_scheduler.StepLR(opt, 1)


def test_a_checkpoint_resumes_its_own_run(tmp_path):
    ckpt = tmp_path / "checkpoint.pt"
    model, opt, sched = parts()
    run = run_id(splits=[("data/landmarks/train", {"generator_version": 4}, 1234)], epochs=8)
    save_checkpoint(ckpt, model, opt, sched, epoch=3, run=run)
    fresh, fresh_opt, fresh_sched = parts()
    assert load_checkpoint(ckpt, fresh, fresh_opt, fresh_sched, run) == {"epoch": 3, "run": run}
    assert torch.equal(fresh.weight, model.weight)
    assert load_checkpoint(tmp_path / "none.pt", *parts()) is None


def test_another_runs_checkpoint_is_set_aside(tmp_path, capsys):
    ckpt = tmp_path / "checkpoint.pt"
    old = run_id(splits=[("data/landmarks/train", {"generator_version": 3}, 1234)], epochs=8)
    new = run_id(splits=[("data/landmarks/train", {"generator_version": 4}, 1234)], epochs=8)
    assert old != new and len(new) == 16
    save_checkpoint(ckpt, *parts(), epoch=8, run=old)
    log_entry((tmp_path / "log.jsonl").open("a"), {"epoch": 8})
    assert load_checkpoint(ckpt, *parts(), new) is None
    assert "is of another run" in capsys.readouterr().out
    assert not ckpt.exists() and (tmp_path / "checkpoint.pt.stale").exists()
    assert json.loads((tmp_path / "log.jsonl.stale").read_text()) == {"epoch": 8}


def test_log_entry_writes_one_line(capsys):
    out = io.StringIO()
    log_entry(out, {"epoch": 1, "loss": 0.5})
    assert out.getvalue() == '{"epoch": 1, "loss": 0.5}\n' and '"loss": 0.5' in capsys.readouterr().out
