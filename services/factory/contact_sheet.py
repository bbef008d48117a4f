"""Contact sheets of a dataset split: photos with segmentation and landmarks drawn on them.

Usage: ``python -m services.factory.contact_sheet DATA --split train --count 24 --out PNG``
"""

import argparse
from pathlib import Path

import cv2
import numpy as np

from services.factory.dataset import DatasetSplit

CLASS_COLORS = np.array(
    [[0, 0, 0], [230, 60, 60], [60, 90, 230], [230, 200, 160], [120, 60, 20], [60, 200, 60]], np.uint8
)
VISIBLE, OCCLUDED = (40, 255, 40), (255, 60, 200)


def overlay(sample: dict) -> np.ndarray:
    """The photo beside a copy with segmentation tinted in and landmarks marked."""
    image = sample["image"]
    seg = CLASS_COLORS[sample["segmentation"]]
    tinted = np.where(sample["segmentation"][..., None] > 0, (0.55 * image + 0.45 * seg).astype(np.uint8), image)
    tinted = np.ascontiguousarray(tinted)
    for pts in sample["landmarks"].values():
        for x, y, v in pts:
            if v > 0:
                cv2.circle(tinted, (int(x), int(y)), 4, VISIBLE if v == 2 else OCCLUDED, -1, cv2.LINE_AA)
                cv2.circle(tinted, (int(x), int(y)), 4, (0, 0, 0), 1, cv2.LINE_AA)
    return np.hstack([image, tinted])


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
