"""``make eval-landmarks``: landmark NE / PCK@0.05 and parsing IoU of the ONNX network.

NE is the design's: per visible landmark, the distance between prediction and truth with x
divided by the image width and y by its height; averaged over landmarks and images.
Prints a table and writes ``reports/eval-landmarks.json`` keyed split -> garment -> metric.

Usage: ``python -m services.factory.eval_landmarks --data DIR --split test [--split holdout]
[--model models/landmarks.onnx]``
"""

import argparse
import json
from pathlib import Path

import numpy as np

from api_schemas.garments import LANDMARK_NAMES, SEGMENTATION_CLASSES, GarmentType
from services.factory.dataset import DatasetSplit
from services.pipeline.landmarks import LandmarkModel

ROOT = Path(__file__).resolve().parents[2]


def evaluate(model: LandmarkModel, split: DatasetSplit) -> dict:
    errors = {g: [[] for _ in LANDMARK_NAMES[g]] for g in GarmentType}
    inter = np.zeros(len(SEGMENTATION_CLASSES))
    union = np.zeros(len(SEGMENTATION_CLASSES))
    for i in range(len(split)):
        sample = split[i]
        h, w = sample["image"].shape[:2]
        pred = model.predict(sample["image"], garment="auto")
        truth = sample["segmentation"]
        for c in range(len(SEGMENTATION_CLASSES)):
            inter[c] += np.sum((pred.segmentation == c) & (truth == c))
            union[c] += np.sum((pred.segmentation == c) | (truth == c))
        for g, pts in sample["landmarks"].items():
            g = GarmentType(g)
            guess = model.predict(sample["image"], garment=g).landmarks[g] if g not in pred.landmarks else pred.landmarks[g]
            for k, ((x, y, v), (px, py, _, _)) in enumerate(zip(pts, guess)):
                if v == 2:
                    errors[g][k].append(np.hypot((px - x) / w, (py - y) / h))
    iou = inter / np.maximum(union, 1)
    report = {}
    for g in GarmentType:
        flat = [e for per in errors[g] for e in per]
        if not flat:
            continue
        report[g.value] = {
            "ne": float(np.mean(flat)),
            "pck05": float(np.mean(np.asarray(flat) < 0.05)),
            "count": len(flat),
            "ne_per_landmark": {n: float(np.mean(e)) if e else None for n, e in zip(LANDMARK_NAMES[g], errors[g])},
            f"iou_{g.value}": float(iou[SEGMENTATION_CLASSES.index(g.value)]),
        }
    report["all"] = {"miou": float(iou.mean()), **{f"iou_{c}": float(v) for c, v in zip(SEGMENTATION_CLASSES, iou)}}
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", action="append", default=None)
    parser.add_argument("--model", default=str(ROOT / "models" / "landmarks.onnx"))
    args = parser.parse_args()
    model = LandmarkModel(args.model, threads=2)
    report = {s: evaluate(model, DatasetSplit(Path(args.data), s)) for s in args.split or ["test"]}
    print(f"{'split':<10}{'garment':<10}{'NE':>8}{'PCK@.05':>9}{'IoU':>7}{'mIoU':>7}")
    for s, r in report.items():
        for g in GarmentType:
            if g.value in r:
                m = r[g.value]
                print(f"{s:<10}{g.value:<10}{m['ne']:>8.4f}{m['pck05']:>9.3f}{m['iou_' + g.value]:>7.3f}{r['all']['miou']:>7.3f}")
    out = ROOT / "reports" / "eval-landmarks.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
