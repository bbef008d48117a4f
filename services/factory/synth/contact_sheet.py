"""Contact sheets of a dataset split: photos with segmentation and landmarks drawn on them.

Usage: ``python -m services.factory.synth.contact_sheet DATA --split train --count 24 --out PNG``
"""

import argparse
from pathlib import Path

import cv2
import numpy as np

from services.factory.synth.dataset import DatasetSplit
from services.pipeline.overlay import draw_overlay


def overlay(sample: dict) -> np.ndarray:
    """The photo beside a copy with segmentation tinted in and landmarks marked."""
    return np.hstack([sample["image"], draw_overlay(sample["image"], sample["segmentation"], sample["landmarks"])])


def contact_sheet(data: Path, split: str, count: int, columns: int = 4) -> np.ndarray:
    ds = DatasetSplit(data, split)
    tiles = [overlay(ds[i]) for i in range(min(count, len(ds)))]
    while len(tiles) % columns:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.hstack(tiles[r : r + columns]) for r in range(0, len(tiles), columns)]
    return np.vstack(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("data")
    parser.add_argument("--split", default="train")
    parser.add_argument("--count", type=int, default=16)
    parser.add_argument("--columns", type=int, default=4)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    sheet = contact_sheet(Path(args.data), args.split, args.count, args.columns)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(args.out, sheet[..., ::-1])
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
