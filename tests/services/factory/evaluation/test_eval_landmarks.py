from types import SimpleNamespace

import numpy as np

from api_schemas.garments import LANDMARK_NAMES, Category, GarmentType
from services.factory.evaluation.eval_landmarks import _hidden_note, _service_note, evaluate, type_hidden
from services.pipeline.landmarks import LandmarkModel
from services.settings import ROOT


def test_type_accuracy_is_kept_apart_for_photos_that_hide_the_type(photos):
    model = LandmarkModel(ROOT / "models" / "landmarks.onnx")
    overall = evaluate(model, photos)["all"]
    for category in ("top", "bottom"):
        targets = sum(1 for i in range(len(photos)) for g in photos.records[i].garments if g.category.value == category)
        assert overall[f"type_photos_{category}_seen"] + overall[f"type_photos_{category}_hidden"] == targets
    assert overall["type_photos_top_hidden"] == 0 and overall["type_accuracy_top_hidden"] is None


def test_a_top_under_a_jacket_and_a_bottom_cut_above_its_hems_hide_their_type():
    record = SimpleNamespace(outfit="jacket")
    image = np.zeros((256, 192, 3), np.uint8)
    top = np.full((len(LANDMARK_NAMES[GarmentType.tshirt]), 3), 50.0)
    assert type_hidden({"record": record, "image": image, "landmarks": {"tshirt": top}}, GarmentType.tshirt)
    names = LANDMARK_NAMES[GarmentType.shorts]
    bottom = np.array([[96.0, 300.0 if n.startswith("hem") else 150.0, 2] for n in names])
    sample = {"record": SimpleNamespace(outfit="separates"), "image": image, "landmarks": {"shorts": bottom}}
    assert type_hidden(sample, GarmentType.shorts)
    bottom[names.index("hem_left_outer"), 1] = 250.0  # one hem in the photo: the length shows
    assert not type_hidden(sample, GarmentType.shorts)
    assert not type_hidden({**sample, "landmarks": {"tshirt": top}}, GarmentType.tshirt)


def test_the_card_shows_the_hidden_type_photos_apart():
    a = {
        "type_accuracy_top_seen": 0.983,
        "type_photos_top_seen": 301,
        "type_accuracy_top_hidden": 0.5,
        "type_photos_top_hidden": 58,
    }
    note = _hidden_note({"test": {"all": a}})
    assert "| test | top | 0.983 (301) | 0.500 (58) |" in note
    assert "| bottom |" not in note
    assert _hidden_note({"test": {"all": {}}}) == ""


def test_the_service_choice_is_scored_beside_the_head_choice(photos):
    head = LandmarkModel(ROOT / "models" / "landmarks.onnx", type_head_categories=frozenset(Category))
    service = LandmarkModel(ROOT / "models" / "landmarks.onnx", type_head_categories=frozenset(), sure_types={})
    overall = evaluate(head, photos, service=service)["all"]
    # without the head and without sure types every target gets its category's default type
    for category, default in ((Category.top, GarmentType.tshirt), (Category.bottom, GarmentType.trousers)):
        table = overall[f"service_type_confusion_{category.value}"]
        assert all(n == 0 for row in table.values() for t, n in row.items() if t != default.value)
        assert sum(row[default.value] for row in table.values()) == sum(
            sum(r.values()) for r in overall[f"type_confusion_{category.value}"].values()
        )
    assert "service_type_accuracy_top" not in evaluate(head, photos)["all"]


def test_the_card_shows_the_service_choice_for_the_categories_it_does_not_trust_the_head_on():
    confusion = {
        "tshirt": {"tshirt": 3, "long_sleeve": 1, "tank_top": 0},
        "long_sleeve": {"tshirt": 0, "long_sleeve": 2, "tank_top": 0},
        "tank_top": {"tshirt": 2, "long_sleeve": 0, "tank_top": 0},
    }
    note = _service_note(
        {"test": {"all": {"service_type_confusion_top": confusion, "service_type_accuracy_top": 0.625}}}
    )
    assert "| test: top (0.625) | tshirt | long_sleeve | tank_top |" in note
    assert "| tank_top | 2 | 0 | 0 |" in note and "long_sleeve from 0.2" in note
    assert _service_note({"test": {"all": {}}}) == ""


def test_the_card_counts_the_epochs_of_every_run_that_made_the_network(tmp_path):
    import json

    from services.factory.evaluation.eval_landmarks import write_card

    logs = [tmp_path / "scratch.jsonl", tmp_path / "finetune.jsonl", tmp_path / "absent.jsonl", tmp_path / "new.jsonl"]
    logs[3].touch()  # a run that has not finished an epoch yet
    for log, n in zip(logs[:2], (3, 2), strict=True):
        log.write_text(
            "".join(json.dumps({"val_ne": 0.02 - k * 1e-3, "val_miou": 0.7, "seconds": 60}) + "\n" for k in range(n))
        )
    card = tmp_path / "card.md"
    report = json.loads((ROOT / "models" / "landmarks.eval.json").read_text())
    write_card(ROOT / "models" / "landmarks.onnx", report, card, logs)
    text = card.read_text()
    assert "3 + 2 + ? + 0 epochs" in text
    assert f"`{logs[0]}`): validation NE by epoch (no flip test) 0.0200, 0.0190, 0.0180" in text
    assert f"`{logs[1]}`): validation NE by epoch (no flip test) 0.0200, 0.0190;" in text
    assert f"`{logs[2]}`): not on this machine." in text
    assert f"`{logs[3]}`): no epoch finished." in text
