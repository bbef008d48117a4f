"""The gate a retrained landmark network passes before it replaces the shipped one: its
figures, from the same evaluations, must be no worse than the shipped model's, committed beside
it (``models/landmarks-real.eval.json``, ``models/landmarks.eval.json``: figures only, no
picture), beyond a tolerance each.

Real photos decide: every figure of ``REAL`` is compared when both reports have the real sets.
The synthetic figures (``SYNTHETIC`` per split and garment type, ``SYNTHETIC_SPLIT`` per split)
are compared only when both reports were made on the same photos: the same digest of the split
(``photos_digest``), or without one the same generator version (a new version changes the test
photos, mostly).

    python -m services.factory.evaluation.gate --real build/candidate/eval-real.json \\
        --synthetic build/candidate/eval-landmarks.json [--shipped-real ...] [--shipped-synthetic ...]

Exits 0 when the candidate passes, 1 with the regressions listed. With ``--same-photos`` it only
says whether the shipped synthetic report was made on the candidate's photos (exit 0) or not (1):
``make gate-landmarks`` then evaluates the shipped network on the candidate's splits, so that a
new generator version is still compared on synthetic photos, both networks on the same ones.
"""

import argparse
import json
import sys
from collections.abc import Iterator
from pathlib import Path

from services.settings import ROOT

# (path in the report, +1 higher is better / -1 lower is better, tolerance)
REAL = (
    ("model/top/iou", +1, 0.01),
    ("model/bottom/iou", +1, 0.01),
    ("model/all/leak", -1, 0.01),
    ("model/all/texel_leak", -1, 0.005),
    ("product/garment/iou", +1, 0.01),
    ("landmarks/blouse/ne", -1, 0.003),
    ("landmarks/trousers/ne", -1, 0.003),
    # The type of a real top or bottom (of 176 / 179 with a reference type; 0.02 is 3-4 photos):
    # version 11's rounds lowered the blouses' by 0.05, long sleeves called T-shirts.
    ("landmarks/blouse/type_accuracy", +1, 0.02),
    ("landmarks/trousers/type_accuracy", +1, 0.02),
    ("model/all/failures", -1, 2),
    ("product/all/failures", -1, 2),
    # A FashionAI photo digitized as its category (forced) that fails: too few usable landmarks.
    ("landmarks/blouse/failures", -1, 0),
    ("landmarks/trousers/failures", -1, 0),
    # Real on-model photos of tops and bottoms refused under ``auto`` (of 300; the shipped and
    # version 12's first round refuse 3): a round that taught absent garments' heatmaps to stay
    # low refused dresses 82 -> 137 and real tops with them (3 -> 28).
    ("model/all/refused", -1, 5),
    # Photos of garments the service does not digitize, refused under ``auto`` (of 200 / 200 / 178):
    # version 9 + 4 won its IoUs partly by calling dresses tops (103 / 94 / 71 -> 90 / 77 / 50);
    # a network must not trade more of the honest "no" away unseen.
    ("landmarks/skirt/refused", +1, 10),
    ("landmarks/dress/refused", +1, 10),
    ("landmarks/outwear/refused", +1, 10),
)
SYNTHETIC = (("ne", -1, 0.002), ("pck05", +1, 0.01))
# Per split: the share of photos whose garments ``auto`` finds right (of 500; 0.01 is 5 photos).
# Version 11's rounds lost it (0.826 -> 0.810, 0.802) with the dresses refused on real photos.
SYNTHETIC_SPLIT = (("auto_accuracy", +1, 0.01),)


def figure(report: dict, path: str) -> float | None:
    value: object = report
    for key in path.split("/"):
        if not isinstance(value, dict) or key not in value:
            return None
        value = value[key]
    return float(value) if isinstance(value, int | float) else None


def _same_photos(shipped: dict, candidate: dict) -> bool:
    """Whether two reports' split holds the same photos: the same digest where both have one (a
    new version may leave a split's photos as they were), else the same generator version."""
    if shipped.get("photos_digest") and candidate.get("photos_digest"):
        return shipped["photos_digest"] == candidate["photos_digest"]
    return shipped.get("generator_version") == candidate.get("generator_version")


def _compared_splits(shipped: dict, candidate: dict) -> list[str]:
    """The splits of the ``candidate``'s synthetic report that the ``shipped`` one has, of the same photos."""
    return [
        split
        for split, garments in candidate.items()
        if split in shipped and _same_photos(shipped[split].get("all", {}), garments.get("all", {}))
    ]


def same_photos(shipped: dict, candidate: dict) -> bool:
    """Whether every split of the ``candidate``'s synthetic report was evaluated on the photos of
    the ``shipped`` report's split of that name."""
    return bool(candidate) and _compared_splits(shipped, candidate) == list(candidate)


def _synthetic(shipped: dict, candidate: dict) -> Iterator[tuple[str, int, float]]:
    for split in _compared_splits(shipped, candidate):
        for name, sign, tolerance in SYNTHETIC_SPLIT:
            yield f"{split}/all/{name}", sign, tolerance
        for garment in candidate[split]:
            if garment == "all" or garment not in shipped[split]:
                continue
            for name, sign, tolerance in SYNTHETIC:
                yield f"{split}/{garment}/{name}", sign, tolerance


def compare(shipped: dict, candidate: dict, checks) -> tuple[int, list[str]]:
    """How many checks both reports have, and those the candidate fails: ``path: shipped ->
    candidate (tolerance)``."""
    failed, compared = [], 0
    for path, sign, tolerance in checks:
        old, new = figure(shipped, path), figure(candidate, path)
        if old is None or new is None:
            continue
        compared += 1
        if sign * (new - old) < -tolerance:
            failed.append(f"{path}: {old:.4f} -> {new:.4f} (allowed {'+' if sign < 0 else '-'}{tolerance:g})")
    return compared, failed


def gate(shipped_real: dict | None, real: dict | None, shipped_synthetic: dict, synthetic: dict) -> list[str]:
    """Every regression of the candidate's reports against the shipped ones; comparing nothing
    at all (a new generator version and no real-photo report) is a failure too."""
    compared, failed = compare(shipped_synthetic, synthetic, list(_synthetic(shipped_synthetic, synthetic)))
    if shipped_real is not None and real is not None:
        more, worse = compare(shipped_real, real, REAL)
        compared, failed = compared + more, failed + worse
    if not compared:
        failed.append("no figure of the shipped model's reports to compare with (run make eval-real, or FORCE=1)")
    return failed


def _load(path: Path | None) -> dict | None:
    return json.loads(path.read_text()) if path is not None and path.exists() else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--synthetic", type=Path, required=True, help="the candidate's eval-landmarks report")
    parser.add_argument("--real", type=Path, default=None, help="the candidate's eval-real report")
    parser.add_argument("--shipped-synthetic", type=Path, default=ROOT / "models" / "landmarks.eval.json")
    parser.add_argument("--shipped-real", type=Path, default=ROOT / "models" / "landmarks-real.eval.json")
    parser.add_argument(
        "--same-photos",
        action="store_true",
        help="only check that the shipped synthetic report is of the candidate's photos (exit 0) or not (1)",
    )
    args = parser.parse_args(argv)
    synthetic, shipped_synthetic = _load(args.synthetic), _load(args.shipped_synthetic) or {}
    if synthetic is None:
        parser.error(f"{args.synthetic} does not exist")
    if args.same_photos:
        same = same_photos(shipped_synthetic, synthetic)
        print(f"gate: {args.shipped_synthetic} is {'' if same else 'not '}of the candidate's synthetic photos")
        return 0 if same else 1
    real, shipped_real = _load(args.real), _load(args.shipped_real)
    if real is None:
        print("gate: no real-photo report for the candidate; synthetic figures only", file=sys.stderr)
    failed = gate(shipped_real, real, shipped_synthetic, synthetic)
    for line in failed:
        print(f"gate: worse than the shipped model: {line}", file=sys.stderr)
    print("gate: " + ("failed" if failed else "passed"))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
