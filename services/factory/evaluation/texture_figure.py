"""Before/after pictures of the texture transfer for ``docs/images/``.

For each photo: the photo with the landmarks and segmentation used, the raw atlas with its
holes through the TPS of the landmarks and outline alone and (when the dense-correspondence
network is shipped) with its points too, the inpainted atlas, the ground-truth atlas, and a
front and back render of the textured garments on the avatar.

Usage: ``python -m services.factory.evaluation.texture_figure --data DIR [--split test] [--count 2]
[--landmarks predicted|truth] --out docs/images/texture_transfer.jpg``
"""

import argparse
from pathlib import Path

import cv2
import numpy as np

from api_schemas.garments import GarmentType
from services.factory.preview import Drawable, render
from services.factory.synth.dataset import DatasetSplit
from services.pipeline.digitize import MODELS, DigitizeOptions, Digitizer
from services.pipeline.landmarks import Prediction
from services.pipeline.transfer import TransferOptions

TILE = 384


def fit(image: np.ndarray, size: int = TILE) -> np.ndarray:
    """``image`` scaled to ``size`` rows, padded white to a ``size`` square."""
    h, w = image.shape[:2]
    scaled = cv2.resize(image, (max(1, round(w * size / h)), size), interpolation=cv2.INTER_AREA)
    out = np.full((size, size, 3), 255, np.uint8)
    x0 = (size - min(scaled.shape[1], size)) // 2
    out[:, x0 : x0 + min(scaled.shape[1], size)] = scaled[:, :size]
    return out


def outfit_renders(digitizer: Digitizer, atlases: dict[GarmentType, np.ndarray]) -> list[np.ndarray]:
    avatar = digitizer.avatar
    drawables = [Drawable(avatar.bodies["default"].vertices, avatar.faces, color=(0.8, 0.63, 0.53))]
    for g, atlas in atlases.items():
        t = digitizer.templates[g]
        drawables.append(Drawable(t.vertices, t.faces, uv=t.uv, texture=atlas))
    lo, hi = avatar.bodies["default"].vertices.min(0), avatar.bodies["default"].vertices.max(0)
    center = (lo + hi) / 2
    return [render(drawables, center + [0, 0.1, s * 3.2], center, (TILE, TILE)) for s in (1, -1)]


def figure(split: DatasetSplit, indices: list[int], digitizer: Digitizer, predicted: bool) -> np.ndarray:
    rows = []
    tps_only = DigitizeOptions(transfer=TransferOptions(dense=False))
    for i in indices:
        sample = split[i]
        if predicted:
            prediction, _ = digitizer.predict(sample["image"], "auto")
        else:
            marks = {GarmentType(g): np.column_stack([p, np.ones(len(p))]) for g, p in sample["landmarks"].items()}
            prediction = Prediction(landmarks=marks, segmentation=sample["segmentation"], garments=list(marks))
        result = digitizer.from_prediction(sample["image"], prediction)
        # The dense correspondence is guided by the landmark network's heatmaps: predictions only.
        dense = digitizer.correspondence is not None and prediction.heatmaps is not None
        before = digitizer.from_prediction(sample["image"], prediction, options=tps_only) if dense else None
        for g, r in result.garments.items():
            if g not in sample["record"].garments:  # a type the network got wrong: no true atlas to show
                continue
            truth = split.atlas(i, g, r.atlas.shape[0])
            rows.append(
                np.hstack(
                    [
                        fit(result.overlay),
                        *([fit(before.garments[g].raw_atlas)] if before is not None else []),
                        fit(r.raw_atlas),
                        fit(r.atlas),
                        fit(truth),
                        *outfit_renders(digitizer, {g: r.atlas}),
                    ]
                )
            )
    return np.vstack(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", default="test")
    parser.add_argument("--count", type=int, default=2, help="photos")
    parser.add_argument("--landmarks", default="predicted", choices=["predicted", "truth"])
    parser.add_argument("--out", default="docs/images/texture_transfer.jpg")
    args = parser.parse_args()
    split = DatasetSplit(Path(args.data), args.split)
    predicted = args.landmarks == "predicted"
    digitizer = Digitizer(MODELS / "landmarks.onnx" if predicted else None, threads=2)  # the shipped correspondence
    picture = figure(split, list(range(min(args.count, len(split)))), digitizer, predicted)
    cv2.imwrite(args.out, picture[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 88])
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
