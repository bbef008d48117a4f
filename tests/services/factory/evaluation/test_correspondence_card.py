import json

from services.factory.evaluation.correspondence_card import training_note


def test_the_training_note_gives_the_last_epoch_s_validation(tmp_path):
    log = tmp_path / "log.jsonl"
    entries = [
        {"epoch": e, "val_error_m": 0.04 - e / 100, "val_confident_error_m": 0.03, "val_side_accuracy": 0.98}
        for e in range(2)
    ]
    log.write_text("".join(json.dumps(e) + "\n" for e in entries))
    note = training_note(log)
    assert "epoch 2" in note and "3.00 cm over garment pixels" in note and "98.0%" in note
    assert f"`{tmp_path.name}/log.jsonl`" in note  # the log it read: a training's or a fine-tune's


def test_a_missing_or_empty_log_is_said_so(tmp_path):
    """A card written while a training has not finished its first epoch (an empty log)."""
    log = tmp_path / "log.jsonl"
    assert "No finished epoch" in training_note(log)
    log.write_text("")
    assert "No finished epoch" in training_note(log)
