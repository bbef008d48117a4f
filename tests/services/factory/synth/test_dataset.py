"""The synthetic generator and the dataset format, on a few real samples."""

import json

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from api_schemas.garments import GARMENT_CLASS, SEGMENTATION_CLASSES
from services.factory.synth.dataset import SPLITS, DatasetSplit, write_dataset
from tests.support.synthetic import dataset_args


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic")
    write_dataset(dataset_args(root, "train", 10))
    write_dataset(dataset_args(root, "test", 4, mode="product"))
    return root


def _near(mask: np.ndarray, x: float, y: float, radius: int = 2) -> bool:
    h, w = mask.shape
    ix, iy = int(x), int(y)
    return bool(mask[max(iy - radius, 0) : iy + radius + 1, max(ix - radius, 0) : ix + radius + 1].any())


def test_loader_reads_every_sample(data):
    for split, count in (("train", 10), ("test", 4)):
        ds = DatasetSplit(data, split)
        assert len(ds) == count
        s = ds[0]
        assert s["image"].shape == (256, 192, 3) and s["segmentation"].shape == (256, 192)
        assert set(np.unique(s["segmentation"])) <= set(range(len(SEGMENTATION_CLASSES)))


def test_landmarks_lie_on_their_garment_or_under_an_occluder(data):
    ds = DatasetSplit(data, "train")
    visible = occluded = by_other = 0
    for i in range(len(ds)):
        s = ds[i]
        for garment, pts in s["landmarks"].items():
            own = s["segmentation"] == GARMENT_CLASS[garment]
            for x, y, v in pts:
                if v == 2:
                    visible += 1
                    assert _near(own, x, y), (i, garment, x, y)
                elif v == 1:  # hidden by the body, hair, another garment or its own sleeve/fold
                    occluded += 1
                    # On an outline: a hand beside a hem leaves the backdrop at the point itself.
                    assert _near(s["segmentation"] > 0, x, y), (i, garment, x, y)
                    if not _near(own, x, y, radius=0):
                        by_other += 1
    assert visible > 20 and by_other >= 1


def _chromaticity(rgb: np.ndarray) -> np.ndarray:
    """Linear-light colour with its brightness divided out: shading drops out for white light."""
    linear = (rgb.astype(np.float64) / 255.0) ** 2.2
    return linear / np.maximum(linear.sum(axis=-1, keepdims=True), 1e-6)


def test_uv_map_reproduces_the_atlas_up_to_shading(data):
    ds = DatasetSplit(data, "train")
    scores = []
    for i in range(len(ds)):
        s = ds[i]
        for garment in s["landmarks"]:
            hit = s["uv_garment"] == GARMENT_CLASS[garment]
            if hit.sum() < 300:
                continue
            # Re-render the garment's pixels from the atlas through the UV map, then blur that
            # and the photo alike: the photo is about 4x smaller than the 512 atlas and its
            # chroma may be subsampled (JPEG 4:2:0).
            atlas = ds.atlas(i, garment)
            uv = (s["uv"][hit] * 512).astype(int).clip(0, 511)
            rendered = np.zeros_like(s["image"])
            rendered[hit] = atlas[uv[:, 1], uv[:, 0]]
            inner = cv2.erode(hit.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0  # no backdrop in the blur
            texel = _chromaticity(cv2.GaussianBlur(rendered, (0, 0), 1.5)[inner])
            pixel = cv2.GaussianBlur(s["image"], (0, 0), 1.5)[inner]
            # Near black, chromaticity is sensor noise: compare the pixels with some light.
            lit = ((pixel.astype(np.float64) / 255.0) ** 2.2).sum(axis=-1) > 0.05
            if lit.sum() < 300 or texel[lit].std(axis=0).max() < 0.03:  # (nearly) one hue
                continue
            scores.append(np.corrcoef(texel[lit].ravel(), _chromaticity(pixel[lit]).ravel())[0, 1])
    assert len(scores) >= 3
    assert min(scores) > 0.5 and np.median(scores) > 0.8, scores


def test_visibility_map_marks_seen_texels(data):
    ds = DatasetSplit(data, "train")
    s = ds[0]
    for garment in s["landmarks"]:
        seen = ds.visibility(s, garment)
        assert 0 < seen.mean() < 0.6


def test_same_seed_same_files_and_split_texture_seeds_disjoint(data, tmp_path):
    write_dataset(dataset_args(tmp_path, "train", 3))
    for i in range(3):
        for suffix in (".jpg", "_seg.png", "_uv.png"):
            name = f"{i:06d}{suffix}"
            assert (tmp_path / "train" / name).read_bytes() == (data / "train" / name).read_bytes()
    for split in ("train", "test"):
        for r in DatasetSplit(data, split).records:
            for g in r.garments.values():
                assert g.texture.seed % 4 == SPLITS[split]


def test_the_digest_names_the_photos_and_changes_with_any_of_them(data, tmp_path):
    write_dataset(dataset_args(tmp_path, "train", 10))
    same = DatasetSplit(tmp_path, "train").digest()
    assert same == DatasetSplit(data, "train").digest() != DatasetSplit(data, "test").digest()
    photo = tmp_path / "train" / "000004_seg.png"
    photo.write_bytes(photo.read_bytes() + b"\0")
    assert DatasetSplit(tmp_path, "train").digest() != same


def test_resume_skips_finished_samples(data):
    before = (data / "train" / "samples.jsonl").read_text()
    write_dataset(dataset_args(data, "train", 10))
    assert (data / "train" / "samples.jsonl").read_text() == before


def test_product_shots_have_no_body(data):
    ds = DatasetSplit(data, "test")
    for i in range(len(ds)):
        s = ds[i]
        assert not (s["segmentation"] == SEGMENTATION_CLASSES.index("skin")).any()
        assert len(s["landmarks"]) == 1


def test_loader_rejects_malformed_records(data, tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "dataset.json").write_text((data / "dataset.json").read_text())
    good = json.loads((data / "train" / "samples.jsonl").read_text().splitlines()[0])
    good["garments"] = {"hat": good["garments"][next(iter(good["garments"]))]}
    (tmp_path / "x" / "samples.jsonl").write_text(json.dumps(good) + "\n")
    with pytest.raises(ValidationError):
        DatasetSplit(tmp_path, "x")


def test_a_folder_of_another_generator_version_is_not_resumed(tmp_path):
    from services.factory.synth.dataset import GENERATOR_VERSION, main

    (tmp_path / "dataset.json").write_text(json.dumps({"generator_version": GENERATOR_VERSION - 1, "splits": {}}))
    with pytest.raises(SystemExit, match=f"version {GENERATOR_VERSION - 1}.*remove it"):
        main(["--out", str(tmp_path), "--split", "train", "--count", "1", "--no-progress"])
    assert not (tmp_path / "train").exists()
