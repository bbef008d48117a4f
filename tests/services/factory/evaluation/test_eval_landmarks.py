from services.factory.evaluation.eval_landmarks import _outfit_note, evaluate
from services.pipeline.landmarks import LandmarkModel
from services.settings import ROOT


def test_type_accuracy_is_kept_apart_for_photos_under_an_open_jacket(photos):
    model = LandmarkModel(ROOT / "models" / "landmarks.onnx")
    overall = evaluate(model, photos)["all"]
    for category in ("top", "bottom"):
        targets = sum(1 for i in range(len(photos)) for g in photos.records[i].garments if g.category.value == category)
        assert overall[f"type_photos_{category}_seen"] + overall[f"type_photos_{category}_jacket"] == targets
    assert overall["type_photos_top_jacket"] == 0 and overall["type_accuracy_top_jacket"] is None


def test_the_card_shows_the_jacket_photos_apart():
    a = {
        "type_accuracy_top_seen": 0.983,
        "type_photos_top_seen": 301,
        "type_accuracy_top_jacket": 0.5,
        "type_photos_top_jacket": 58,
    }
    note = _outfit_note({"test": {"all": a}})
    assert "| test | top | 0.983 (301) | 0.500 (58) |" in note
    assert "bottom" not in note
    assert _outfit_note({"test": {"all": {}}}) == ""
