"""``make eval-landmarks``: landmark NE / PCK@0.05 and parsing IoU of the ONNX network.

NE is the design's: per visible landmark, the distance between prediction and truth with x
divided by the image width and y by its height; averaged over landmarks and images.
Prints a table and writes ``reports/eval-landmarks.json`` keyed split -> garment -> metric.

Usage: ``python -m services.factory.evaluation.eval_landmarks --data DIR --split test [--split holdout]
[--model models/landmarks.onnx]``
"""

import argparse
import json
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from api_schemas.garments import (
    CATEGORY_TYPES,
    GARMENT_CLASS,
    LANDMARK_NAMES,
    SEGMENTATION_CLASSES,
    Category,
    GarmentType,
)
from services.factory.synth.dataset import DatasetSplit
from services.pipeline.digitize import OTHER_SHARE
from services.pipeline.landmarks import SURE_TYPES, TYPE_HEAD_CATEGORIES, LandmarkModel
from services.pipeline.onnx_session import cpu_session

ROOT = Path(__file__).resolve().parents[3]


def evaluate(
    model: LandmarkModel, split: DatasetSplit, per_sample: list | None = None, service: LandmarkModel | None = None
) -> dict:
    """Metrics of one split; ``per_sample`` (if given) receives ``(index, mean NE)``.

    Types: each target's category is asked for and the type the network chooses is scored
    (``confusion[category][true][chosen]``), and apart for the photos that hide what tells the
    type (:func:`type_hidden`; ``type_accuracy_<category>_hidden`` / ``_seen``). ``service``: a
    model with the service's type rules (``TYPE_HEAD_CATEGORIES``, ``SURE_TYPES``), whose choice
    is scored too (``service_type_accuracy_<category>``, ``service_type_confusion_<category>``). Refusal: photos
    without a target (a dress) must find nothing under ``auto`` and show other clothing over
    ``OTHER_SHARE`` of the photo.
    """
    errors = {g: [[] for _ in LANDMARK_NAMES[g]] for g in GarmentType}
    auto_right = 0
    confusion = {c: {t: dict.fromkeys(CATEGORY_TYPES[c], 0) for t in CATEGORY_TYPES[c]} for c in Category}
    served = {c: {t: dict.fromkeys(CATEGORY_TYPES[c], 0) for t in CATEGORY_TYPES[c]} for c in Category}
    refusals, unsupported = 0, 0
    by_view = {c: {"hidden": [0, 0], "seen": [0, 0]} for c in Category}  # [right, all]
    inter = np.zeros(len(SEGMENTATION_CLASSES))
    union = np.zeros(len(SEGMENTATION_CLASSES))
    for i in tqdm(range(len(split)), desc=split.dir.name, unit="photo", disable=None, leave=False):
        sample = split[i]
        h, w = sample["image"].shape[:2]
        pred = model.predict(sample["image"], garment="auto")
        truth = sample["segmentation"]
        for c in range(len(SEGMENTATION_CLASSES)):
            inter[c] += np.sum((pred.segmentation == c) & (truth == c))
            union[c] += np.sum((pred.segmentation == c) | (truth == c))
        auto_right += {g.category for g in pred.garments} == {GarmentType(g).category for g in sample["landmarks"]}
        if not sample["landmarks"]:
            unsupported += 1
            refusals += not pred.garments and pred.other_share >= OTHER_SHARE
        mine = []
        for g, pts in sample["landmarks"].items():
            g = GarmentType(g)
            asked = model.predict(sample["image"], garment=g.category)
            (chosen,) = asked.garments
            confusion[g.category][g][chosen] += 1
            if service is not None:
                # where both trust the head the service chooses as the head does: no second pass
                both = g.category in service.type_head_categories and g.category in model.type_head_categories
                served[g.category][g][chosen if both else service.predict(sample["image"], g.category).garments[0]] += 1
            tally = by_view[g.category]["hidden" if type_hidden(sample, g) else "seen"]
            tally[0] += chosen == g
            tally[1] += 1
            guess = asked.landmarks[chosen]
            for k, ((x, y, v), (px, py, _, _)) in enumerate(zip(pts, guess, strict=True)):
                if v == 2:
                    errors[g][k].append(np.hypot((px - x) / w, (py - y) / h))
                    mine.append(errors[g][k][-1])
        if per_sample is not None and mine:
            per_sample.append((i, float(np.mean(mine))))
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
            "ne_per_landmark": {
                n: float(np.mean(e)) if e else None for n, e in zip(LANDMARK_NAMES[g], errors[g], strict=True)
            },
            f"iou_{g.value}": float(iou[GARMENT_CLASS[g]]),
        }
    report["all"] = {
        "generator_version": split.meta.get("generator_version"),  # figures compare within a version
        "photos_digest": split.digest(),  # or on the same photos
        "miou": float(iou.mean()),
        **{f"iou_{c}": float(v) for c, v in zip(SEGMENTATION_CLASSES, iou, strict=True)},
        "auto_accuracy": auto_right / max(len(split), 1),
        "unsupported_photos": unsupported,
        "unsupported_refused": refusals / unsupported if unsupported else None,
    }
    for c in Category:
        for prefix, table in (("", confusion[c]), ("service_", served[c])):
            if prefix and service is None:
                continue
            total = sum(sum(row.values()) for row in table.values())
            report["all"][f"{prefix}type_accuracy_{c.value}"] = (
                sum(table[t][t] for t in table) / total if total else None
            )
            report["all"][f"{prefix}type_confusion_{c.value}"] = {
                t.value: {k.value: n for k, n in row.items()} for t, row in table.items()
            }
        for group, (right, n) in by_view[c].items():
            report["all"][f"type_accuracy_{c.value}_{group}"] = right / n if n else None
            report["all"][f"type_photos_{c.value}_{group}"] = n
    return report


def type_hidden(sample: dict, garment: GarmentType) -> bool:
    """Whether the photo of ``sample`` hides what tells ``garment``'s type from the others of its
    category: a top under an open jacket (the sleeves seen are the jacket's), a bottom whose hem
    points all lie outside the photo (an upper-body framing cut above the hems)."""
    if garment.category is Category.top:
        return sample["record"].outfit == "jacket"
    h, w = sample["image"].shape[:2]
    pts = np.asarray(sample["landmarks"][garment], float)
    hems = [i for i, n in enumerate(LANDMARK_NAMES[garment]) if n.startswith("hem")]
    x, y = pts[hems, 0], pts[hems, 1]
    return not ((x >= 0) & (x < w) & (y >= 0) & (y < h)).any()


def figure(model: LandmarkModel, split: DatasetSplit, per_sample: list, count: int = 4) -> np.ndarray:
    """Rows of test photos: the truth (left of each pair) and the prediction (right); the
    first row random samples, the second the worst by mean NE."""
    from services.pipeline.overlay import draw_overlay

    ranked = sorted(per_sample, key=lambda t: t[1])
    rng = np.random.default_rng(0)
    picks = [ranked[k] for k in sorted(rng.choice(len(ranked), count, replace=False))] + ranked[-count:][::-1]
    tiles = []
    for i, ne in picks:
        sample = split[i]
        pred = model.predict(sample["image"], garment="auto")
        marks = {
            g: model.predict(sample["image"], garment=GarmentType(g).category).landmarks for g in sample["landmarks"]
        }
        marks = {g: next(iter(m.values())) for g, m in marks.items()}
        truth = draw_overlay(sample["image"], sample["segmentation"], sample["landmarks"])
        guess = draw_overlay(sample["image"], pred.segmentation, marks)
        cv2.putText(guess, f"NE {ne:.3f}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 2, cv2.LINE_AA)
        cv2.putText(guess, f"NE {ne:.3f}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(np.hstack([truth, guess, np.full((truth.shape[0], 6, 3), 255, np.uint8)]))
    rows = [np.hstack(tiles[r : r + count]) for r in range(0, len(tiles), count)]
    return np.vstack(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", action="append", default=None)
    parser.add_argument("--model", default=str(ROOT / "models" / "landmarks.onnx"))
    parser.add_argument("--card", default="", help="also write the model card here")
    parser.add_argument("--out", default=str(ROOT / "reports" / "eval-landmarks.json"), help="the report (JSON)")
    parser.add_argument("--figure", default="", help="also draw predictions on the first split here (JPEG)")
    parser.add_argument(
        "--log",
        action="append",
        default=None,
        help="training log for the card, once per run in the order they ran (default build/landmarks/log.jsonl;"
        " a run that went on from an earlier one's network after it)",
    )
    args = parser.parse_args()
    # The type head for every category: what the network can tell (the service trusts it for
    # the categories of services.pipeline.landmarks.TYPE_HEAD_CATEGORIES only).
    model = LandmarkModel(args.model, threads=2, type_head_categories=frozenset(Category))
    service = LandmarkModel(args.model, threads=2)
    report, ranked = {}, {}
    for s in args.split or ["test"]:
        ranked[s] = []
        report[s] = evaluate(model, DatasetSplit(Path(args.data), s), ranked[s], service)
    print(f"{'split':<10}{'garment':<10}{'NE':>8}{'PCK@.05':>9}{'IoU':>7}{'mIoU':>7}")
    for s, r in report.items():
        for g in GarmentType:
            if g.value in r:
                m = r[g.value]
                print(
                    f"{s:<10}{g.value:<10}{m['ne']:>8.4f}{m['pck05']:>9.3f}"
                    f"{m['iou_' + g.value]:>7.3f}{r['all']['miou']:>7.3f}"
                )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n")
    if args.card:
        logs = [Path(p) for p in args.log or [ROOT / "build" / "landmarks" / "log.jsonl"]]
        write_card(Path(args.model), report, Path(args.card), logs)
    if args.figure:
        first = next(iter(report))
        picture = figure(model, DatasetSplit(Path(args.data), first), ranked[first])
        cv2.imwrite(args.figure, picture[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 88])
        print(f"wrote {args.figure}")


def write_card(model_path: Path, report: dict, card: Path, logs: list[Path]) -> None:
    """The model card next to the ONNX file: data, command, input, outputs, metrics, size, and
    the training ``logs`` of the runs that made it (from scratch, then any that went on from it;
    one not on this machine is said to be missing)."""
    rows = []
    for split, r in report.items():
        for g in GarmentType:
            if g.value in r:
                m = r[g.value]
                rows.append(
                    f"| {split} | {g.value} | {m['ne']:.4f} | {m['pck05']:.3f} | {m['iou_' + g.value]:.3f} | "
                    f"{r['all']['miou']:.3f} |"
                )
    epochs = " + ".join(str(len(_log_entries(log))) if log.exists() else "?" for log in logs)
    first = next(iter(report))
    per_landmark = []
    for g in GarmentType:
        if g.value in report[first]:
            cells = ", ".join(
                f"{n} {v:.4f}" for n, v in report[first][g.value]["ne_per_landmark"].items() if v is not None
            )
            per_landmark.append(f"- {g.value}: {cells}")
    auto = ", ".join(f"{split} {r['all']['auto_accuracy']:.3f}" for split, r in report.items())
    refused = ", ".join(
        f"{split} {r['all']['unsupported_refused']:.3f} of {r['all']['unsupported_photos']}"
        for split, r in report.items()
        if r["all"]["unsupported_refused"] is not None
    )
    types = "\n".join(_type_table(split, r["all"], c) for split, r in report.items() for c in Category)
    has_presence = "present" in {o.name for o in cpu_session(model_path, 1).get_outputs()}
    heads = "a type head and a presence head" if has_presence else "a type head"
    presence = (
        ", and `present (1, 2)`\n  logits (a sigmoid each: a supported top, a supported bottom in the"
        " photo; `auto` needs\n  `MIN_PRESENCE`)"
        if has_presence
        else ""
    )
    card.write_text(
        f"""# {model_path.name}: garment landmarks and parsing

- Network: `services/factory/training/landmark_net.py` (JPPNet-style: shared encoder, parsing head, landmark
  heatmaps, refinement fed with both, {heads} fed with all three), trained from scratch
  (`make train-landmarks`: a one-cycle schedule, then a warm restart, `--restart-epochs`) and further
  from its own network (`make finetune-landmarks`: a cosine restart, then the weights averaged with
  the network it started from, `services/factory/training/weight_average.py`), {epochs} epochs.
- Data: `make train-landmarks` generates 7000 on-model and 3000 product-shot synthetic photos
  (192x256) with 10 texture families, 5 lighting presets and 5 body shapes, every top type
  (T-shirt, long sleeve, tank top) and bottom type (trousers, shorts), and outfits with skirts,
  dresses and open jackets as class `other`; the `holdout` split uses the 2 other families
  (camouflage, text), the warm-window light and the other 2 bodies.
- Command: `make train-landmarks` (data, training, ONNX export, evaluation); `make eval-landmarks`;
  on real photos `make eval-real` (`models/landmarks-real.md`).
- Input: `image (1, 3, 256, 192)` float RGB in [0, 1], the photo letterboxed (white) to 3:4.
- Outputs: `heatmaps (1, 22, 64, 48)` (top 14 then bottom 8, order of the design),
  `parse (1, 6, 64, 48)` logits of the design's classes and `types (1, 5)` logits (tshirt,
  long_sleeve, tank_top | trousers, shorts; a softmax within each category){presence}. Decoding:
  `services/pipeline/landmarks.py`.
- Size: {model_path.stat().st_size / 1e6:.2f} MB.

| split | garment | NE | PCK@0.05 | garment IoU | mIoU |
| --- | --- | --- | --- | --- | --- |
"""
        + "\n".join(rows)
        + f"""

`auto` garment detection (the set of categories found equals the photo's): {auto}.
Photos whose only garments are unsupported (dresses) refused as `unsupported-garment`: {refused}.

Type accuracy of the type head (the category asked for, the type it chooses; the service uses it
for the categories of `TYPE_HEAD_CATEGORIES` in `services/pipeline/landmarks.py` and gives the
others their default type); rows are the truth:

{types}
{_hidden_note(report)}{_service_note(report)}

NE per landmark ({first} split):

"""
        + "\n".join(per_landmark)
        + "\n"
        + _inference_note()
        + "".join(_training_note(log) for log in logs)
    )


def _hidden_note(report: dict) -> str:
    """Type accuracy apart for the photos that hide what tells the type (:func:`type_hidden`)."""
    rows = []
    for split, r in report.items():
        a = r["all"]
        for c in Category:
            seen, hidden = a.get(f"type_accuracy_{c.value}_seen"), a.get(f"type_accuracy_{c.value}_hidden")
            if seen is None or hidden is None:
                continue
            rows.append(
                f"| {split} | {c.value} | {seen:.3f} ({a[f'type_photos_{c.value}_seen']}) | "
                f"{hidden:.3f} ({a[f'type_photos_{c.value}_hidden']}) |"
            )
    if not rows:
        return ""
    head = (
        "Type accuracy apart for the photos that hide what tells the type: a top under an open jacket "
        "(the sleeves seen are the jacket's), a bottom whose hems are all out of the photo (an "
        "upper-body framing); photos in brackets:\n\n"
        "| split | category | type seen | type hidden |\n| --- | --- | --- | --- |\n"
    )
    return head + "\n".join(rows) + "\n"


def _type_table(split: str, overall: dict, category: Category, prefix: str = "") -> str:
    """The confusion table of ``prefix`` (``""``: the head's choice, ``"service_"``: the service's)."""
    confusion = overall[f"{prefix}type_confusion_{category.value}"]
    names = list(confusion)
    accuracy = overall[f"{prefix}type_accuracy_{category.value}"] or 0
    head = f"| {split}: {category.value} ({accuracy:.3f}) | " + " | ".join(names)
    lines = [head + " |", "| --- " * (len(names) + 1) + "|"]
    lines += [f"| {t} | " + " | ".join(str(confusion[t][k]) for k in names) + " |" for t in names]
    return "\n".join(lines) + "\n"


def _service_note(report: dict) -> str:
    """The type the service chooses where it does not trust the head (``SURE_TYPES``)."""
    tables = [
        _type_table(split, r["all"], c, "service_")
        for split, r in report.items()
        for c in Category
        if c not in TYPE_HEAD_CATEGORIES and f"service_type_confusion_{c.value}" in r["all"]
    ]
    if not tables:
        return ""
    sure = "; ".join(
        f"{c.value}: " + ", ".join(f"{t.value} from {p}" for t, p in v.items()) for c, v in SURE_TYPES.items()
    )
    return (
        "\nThe type the service chooses where it does not trust the head (the category's default type,\n"
        "unless the head gives a type of `SURE_TYPES` its threshold, and a type of `BARE_ARMS` sees skin\n"
        f"beside it; {sure}):\n\n" + "\n".join(tables)
    )


def _inference_note() -> str:
    bench = ROOT / "reports" / "bench.json"
    timing = json.loads(bench.read_text()).get("landmarks") if bench.exists() else None
    if not timing:
        return ""
    return (
        f"\nInference (`make bench`, `services/pipeline/landmarks.py` with the flip test, pre- and post-processing\n"
        f"included, {timing['photo']} photo): {timing['threads_2_ms']:.0f} ms with 2 threads, "
        f"{timing['threads_1_ms']:.0f} ms with 1.\n"
    )


def _log_entries(log: Path) -> list[dict]:
    return [json.loads(line) for line in log.read_text().splitlines() if line.strip()]


def _training_note(log: Path) -> str:
    shown = log.relative_to(ROOT) if log.is_relative_to(ROOT) else log
    if not log.exists():
        return f"\nTraining log (`{shown}`): not on this machine.\n"
    entries = _log_entries(log)
    if not entries:  # a run that has not finished an epoch
        return f"\nTraining log (`{shown}`): no epoch finished.\n"
    ne = ", ".join(f"{e['val_ne']:.4f}" for e in entries)
    minutes = [e["seconds"] / 60 for e in entries]
    return (
        f"\nTraining log (`{shown}`): validation NE by epoch (no flip test) {ne}; "
        f"validation mIoU {entries[0]['val_miou']:.2f} -> {entries[-1]['val_miou']:.2f}; "
        f"a median {np.median(minutes):.1f} minutes an epoch on this machine ({min(minutes):.0f}-{max(minutes):.0f}, "
        f"the slower ones waiting on other jobs), {sum(minutes):.0f} in all.\n"
    )


if __name__ == "__main__":
    main()
