"""The stages after the landmarks, on a real synthetic photo with its true landmarks."""

import json

import numpy as np
import pytest

from api_schemas.garments import LANDMARK_NAMES, Category, GarmentType
from services.pipeline import atlas as codes
from services.pipeline.digitize import DigitizeError, DigitizeOptions, Digitizer
from services.pipeline.landmarks import Prediction
from tests.support.gltf_validator import validate


@pytest.fixture(scope="module")
def digitizer():
    return Digitizer(landmark_model=None)


def truth(sample) -> Prediction:
    lms = {GarmentType(g): np.column_stack([p, np.ones(len(p))]) for g, p in sample["landmarks"].items()}
    return Prediction(landmarks=lms, segmentation=sample["segmentation"], garments=list(lms))


def test_artifacts_of_a_photo(photos, digitizer, tmp_path):
    sample = photos[0]
    result = digitizer.from_prediction(sample["image"], truth(sample), options=DigitizeOptions(atlas_size=512))
    paths = {p.name: p for p in result.write(tmp_path)}
    for name in (
        "atlas.png",
        "garment.glb",
        "outfit.glb",
        "landmarks.json",
        "segmentation.png",
        "overlay.png",
        "result.json",
        "source.png",
    ):
        assert name in paths
    reports = validate(paths["garment.glb"], paths["outfit.glb"])
    assert all(r["numErrors"] == 0 for r in reports), reports
    report = json.loads(paths["result.json"].read_text())
    for g, r in result.garments.items():
        q = report["quality"][g.value]
        assert q["texture_seen"] > 0.1  # the photo is head to mid-thigh: its trousers are half out of frame
        assert abs(q["texture_seen"] + q["texture_copied"] + q["texture_inpainted"] + q["texture_seen_back"] - 1) < 1e-3
        assert not (r.source == codes.HOLE).any()
        # Known texels are never altered by the inpainting.
        seen = r.source == codes.SEEN
        assert np.array_equal(r.atlas[seen], r.raw_atlas[seen])
        # Bled: the gaps between panels carry panel colours, not black.
        assert r.atlas[r.source == codes.OUTSIDE].mean() > 5
    assert set(report["timings_ms"]) >= {"transfer", "inpaint", "export", "total"}
    marks = json.loads(paths["landmarks.json"].read_text())
    for g in result.garments:
        assert len(marks[g.value]["names"]) == len(marks[g.value]["points"])


def test_without_a_landmark_model_or_with_a_bad_method(photos, digitizer):
    sample = photos[0]
    with pytest.raises(DigitizeError, match="no landmark model"):
        digitizer.digitize(sample["image"])
    with pytest.raises(DigitizeError, match="unknown inpainting method"):
        digitizer.from_prediction(sample["image"], truth(sample), options=DigitizeOptions(inpaint="magic"))
    pred = truth(sample)
    for lm in pred.landmarks.values():
        lm[:, 3] = 0
    with pytest.raises(DigitizeError, match="usable landmarks"):
        digitizer.from_prediction(sample["image"], pred, options=DigitizeOptions(atlas_size=256))
    with pytest.raises(DigitizeError, match="no avatar body 'giant'; choose from"):
        digitizer.from_prediction(sample["image"], truth(sample), options=DigitizeOptions(body="giant"))


def test_a_bug_inside_the_transfer_is_not_reported_as_the_photo_s_fault(photos, digitizer, monkeypatch):
    """Only the transfer's own errors are the client's; anything else propagates with its
    traceback (the worker logs it and fails the job as an internal error)."""
    from services.pipeline import digitize

    def broken(*args, **kwargs):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setattr(digitize, "transfer", broken)
    sample = photos[0]
    with pytest.raises(ValueError, match="broadcast") as caught:
        digitizer.from_prediction(sample["image"], truth(sample), options=DigitizeOptions(atlas_size=256))
    assert not isinstance(caught.value, DigitizeError)


def test_auto_is_the_ring_fill_and_the_network_runs_when_asked_for(photos, tmp_path, monkeypatch):
    """``auto`` is what ``AUTO_INPAINT`` names per category: the network where it names it
    and one is loaded, else ``ring``; asking for the network without one is an error. Every
    fill fills the same holes and keeps every seen texel."""
    from services.pipeline import digitize

    assert digitize.AUTO_INPAINT == {Category.top: "ring", Category.bottom: "ring"}
    monkeypatch.setitem(digitize.AUTO_INPAINT, Category.top, "network")  # as when a network earns it
    import torch

    from services.factory.training.inpaint_net import InpaintNet
    from services.factory.training.train_inpaint import export_onnx

    torch.manual_seed(0)
    export_onnx(InpaintNet(width=8), tmp_path / "inpaint.onnx")
    with_network = Digitizer(landmark_model=None, inpaint_model=tmp_path / "inpaint.onnx")
    classical = Digitizer(landmark_model=None, inpaint_model=None)
    sample = next(photos[i] for i in range(len(photos)) if len(photos[i]["landmarks"]) == 2)
    runs = {
        name: d.from_prediction(sample["image"], truth(sample), options=DigitizeOptions(atlas_size=512, inpaint=m))
        for name, d, m in (
            ("auto", with_network, "auto"),
            ("ring", classical, "ring"),
            ("network", with_network, "network"),
            ("classical auto", classical, "auto"),
        )
    }
    top, bottom = GarmentType.tshirt, GarmentType.trousers
    assert np.array_equal(runs["auto"].garments[top].atlas, runs["network"].garments[top].atlas)
    assert np.array_equal(runs["auto"].garments[bottom].atlas, runs["ring"].garments[bottom].atlas)
    for g, r in runs["network"].garments.items():
        assert np.array_equal(runs["classical auto"].garments[g].atlas, runs["ring"].garments[g].atlas)
        assert np.array_equal(r.source, runs["ring"].garments[g].source)
        seen = r.source == codes.SEEN
        assert np.array_equal(r.atlas[seen], r.raw_atlas[seen])
    assert runs["auto"].inpainting == {top: "network", bottom: "ring"}
    assert runs["classical auto"].result_json()["inpainting"] == {"tshirt": "ring", "trousers": "ring"}
    with pytest.raises(DigitizeError, match="needs models/inpaint.onnx"):
        classical.from_prediction(sample["image"], truth(sample), options=DigitizeOptions(inpaint="network"))
    monkeypatch.undo()
    default = with_network.from_prediction(sample["image"], truth(sample), options=DigitizeOptions(atlas_size=256))
    assert default.inpainting == {top: "ring", bottom: "ring"}


def test_the_type_is_forced_or_the_category_s_default_and_absent_landmarks_are_dropped(photos):
    """A top stands for its default type (the type head is trusted for bottoms only), a bottom's
    type comes from the network with its confidence; a forced type is kept as asked; a tank
    top's cuffs, which it lacks, are neither visible nor confident."""
    digitizer = Digitizer()
    image = next(s["image"] for s in (photos[i] for i in range(len(photos))) if "tshirt" in s["landmarks"])
    top, _ = digitizer.predict(image, "top")
    assert top.garments == [GarmentType.tshirt] and top.type_source == {GarmentType.tshirt: "default"}
    bottom, _ = digitizer.predict(image, Category.bottom)
    (kind,) = bottom.garments
    assert kind.category is Category.bottom and bottom.type_source == {kind: "network"}
    assert 0.5 <= bottom.type_confidence[kind] <= 1.0
    forced, _ = digitizer.predict(image, "long_sleeve")
    assert forced.garments == [GarmentType.long_sleeve] and forced.type_source == {GarmentType.long_sleeve: "forced"}
    assert np.array_equal(forced.landmarks[GarmentType.long_sleeve], top.landmarks[GarmentType.tshirt])
    tank, _ = digitizer.predict(image, "tank_top")
    points = tank.landmarks[GarmentType.tank_top]
    cuffs = np.array([n.startswith("cuff") for n in LANDMARK_NAMES[GarmentType.tank_top]])
    assert (points[cuffs, 2:] == 0).all() and (points[~cuffs, 3] > 0).all()
    result = digitizer.from_prediction(image, tank, options=DigitizeOptions(atlas_size=256))
    versions = result.result_json()["versions"]
    assert versions["landmarks"].startswith("sha256:") and list(versions["templates"]) == ["tank_top"]
    (info,) = result.result_json()["types"].values()
    assert list(result.result_json()["types"]) == ["tank_top"] and info["type_source"] == "forced"
    assert info["category"] == "top" and (info["confidence"] is None or 0 <= info["confidence"] <= 1)
    marks = result.landmarks_json()["tank_top"]
    assert [p[2] for p, n in zip(marks["points"], marks["names"], strict=True) if n.startswith("cuff")] == [0] * 4


def test_an_unusable_back_photo_is_a_warning_the_job_result_can_hold(photos, digitizer):
    """A back photo without usable landmarks is not used; the result says so in ``warnings``,
    which the stored job result (``JobResult``) validates."""
    from api_schemas.jobs import JobResult

    sample = photos[0]
    front = truth(sample)
    blind = Prediction(
        landmarks={g: np.zeros_like(p) for g, p in front.landmarks.items()},
        segmentation=np.zeros_like(sample["segmentation"]),
        garments=front.garments,
    )
    result = digitizer.from_prediction(
        sample["image"], front, back=(sample["image"], blind), options=DigitizeOptions(atlas_size=256)
    )
    summary = result.result_json()
    assert len(summary["warnings"]) == len(front.garments)
    assert all("back photo not used" in w for w in summary["warnings"])
    assert JobResult.model_validate(summary).warnings == summary["warnings"]


class _Parsed:
    """A landmark model that answers one prediction (the refusal rules, not the network, are tested)."""

    def __init__(self, prediction: Prediction) -> None:
        self.prediction = prediction

    def predict(self, image, garment="auto") -> Prediction:
        return self.prediction


def test_a_photo_of_only_unsupported_clothing_is_refused_as_such(photos):
    """Nothing found and a large share parsed as other clothing (a dress): ``unsupported-garment``;
    nothing found on an empty photo: ``no-garment``; a top found beside a skirt: digitized, with
    the skirt's skipping in the warnings."""
    sample = photos[0]
    digitizer = Digitizer(landmark_model=None)
    empty = np.zeros_like(sample["segmentation"])
    digitizer.landmarks = _Parsed(Prediction(landmarks={}, segmentation=empty, garments=[], other_share=0.3))
    with pytest.raises(DigitizeError, match="does not digitize") as refused:
        digitizer.predict(sample["image"])
    assert refused.value.code == "unsupported-garment"
    digitizer.landmarks = _Parsed(Prediction(landmarks={}, segmentation=empty, garments=[], other_share=0.01))
    with pytest.raises(DigitizeError, match="no top or bottom") as nothing:
        digitizer.predict(sample["image"])
    assert nothing.value.code == "no-garment"
    top = truth(sample)
    top.landmarks = {GarmentType.tshirt: top.landmarks[GarmentType.tshirt]}
    top.garments, top.other_share = [GarmentType.tshirt], 0.2
    digitizer.landmarks = _Parsed(top)
    prediction, _ = digitizer.predict(sample["image"])
    result = digitizer.from_prediction(sample["image"], prediction, options=DigitizeOptions(atlas_size=256))
    assert list(result.garments) == [GarmentType.tshirt]
    assert result.result_json()["warnings"][0].startswith("other clothing skipped")
