"""``garment-digitize`` on a real synthetic photo with the shipped landmark model."""

import json

import cv2
import pytest

from services.pipeline.cli import main
from services.pipeline.digitize import MODELS
from tests.support.gltf_validator import validate


@pytest.mark.skipif(not (MODELS / "landmarks.onnx").exists(), reason="models/landmarks.onnx is not built yet")
def test_digitize_a_photo(photos, tmp_path):
    photo = tmp_path / "photo.jpg"
    cv2.imwrite(str(photo), photos[0]["image"][..., ::-1])
    out = tmp_path / "out"
    assert main([str(photo), "--garment", "auto", "--out", str(out), "--atlas-size", "512", "--threads", "1"]) == 0
    for name in (
        "atlas.png",
        "garment.glb",
        "outfit.glb",
        "landmarks.json",
        "segmentation.png",
        "overlay.png",
        "result.json",
    ):
        assert (out / name).exists(), name
    assert all(r["numErrors"] == 0 for r in validate(out / "garment.glb", out / "outfit.glb"))
    result = json.loads((out / "result.json").read_text())
    assert result["garments"] and "landmarks" in result["timings_ms"]


def test_bad_input_exits_2_with_a_message(photos, tmp_path, capsys):
    text = tmp_path / "photo.jpg"
    text.write_text("not a photo")
    assert main([str(text), "--out", str(tmp_path / "out")]) == 2
    assert "not a readable JPEG, PNG or WebP image" in capsys.readouterr().err
    assert main([str(tmp_path / "missing.jpg"), "--out", str(tmp_path / "out")]) == 2
    photo = tmp_path / "real.png"
    cv2.imwrite(str(photo), photos[0]["image"][..., ::-1])
    assert main([str(photo), "--out", str(tmp_path / "out"), "--model", str(tmp_path / "none.onnx")]) == 2
    assert "landmark model" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
