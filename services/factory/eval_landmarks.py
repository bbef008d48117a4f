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
    parser.add_argument("--card", default="", help="also write the model card here")
    parser.add_argument("--log", default=str(ROOT / "build" / "landmarks" / "log.jsonl"), help="training log, for the card")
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
    if args.card:
        write_card(Path(args.model), report, Path(args.card), Path(args.log))


def write_card(model_path: Path, report: dict, card: Path, log: Path) -> None:
    """The model card next to the ONNX file: data, command, input, outputs, metrics, size."""
    rows = []
    for split, r in report.items():
        for g in GarmentType:
            if g.value in r:
                m = r[g.value]
                rows.append(f"| {split} | {g.value} | {m['ne']:.4f} | {m['pck05']:.3f} | {m['iou_' + g.value]:.3f} | {r['all']['miou']:.3f} |")
    epochs = len(log.read_text().splitlines()) if log.exists() else "?"
    card.write_text(f"""# {model_path.name}: garment landmarks and parsing

- Network: `services/factory/landmark_net.py` (JPPNet-style: shared encoder, parsing head, landmark
  heatmaps, refinement fed with both), trained from scratch, {epochs} epochs.
- Data: `make train-landmarks` generates 7000 on-model and 1500 product-shot synthetic photos
  (192x256) with 10 texture families, 5 lighting presets and 5 body shapes; the `holdout` split uses
  the 2 other families (camouflage, text), the warm-window light and the other 2 bodies.
- Command: `make train-landmarks` (data, training, ONNX export, evaluation); `make eval-landmarks`.
- Input: `image (1, 3, 256, 192)` float RGB in [0, 1], the photo letterboxed (white) to 3:4.
- Outputs: `heatmaps (1, 22, 64, 48)` (T-shirt 14 then trousers 8, order of the design) and
  `parse (1, 6, 64, 48)` logits of the design's classes. Decoding: `services/pipeline/landmarks.py`.
- Size: {model_path.stat().st_size / 1e6:.2f} MB.

| split | garment | NE | PCK@0.05 | garment IoU | mIoU |
| --- | --- | --- | --- | --- | --- |
""" + "\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
