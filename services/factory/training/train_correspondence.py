"""Train the dense-correspondence network on synthetic data, export it to ONNX.

Usage: ``python -m services.factory.training.train_correspondence --data DIR [--data DIR ...]
--val DIR --out models/correspondence.onnx [--epochs N] [--work build/correspondence]``.
Resumes from the checkpoint in ``--work`` when it is of the same run; logs one JSON line per
epoch to ``--work/log.jsonl``.

The targets are ``dense_targets``' (the generator's UV map through the templates).
"""

import argparse
import time
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.nn import functional as F
from tqdm import tqdm

from services.factory.synth.dataset import DatasetSplit
from services.factory.training.checkpoints import export_onnx as write_onnx
from services.factory.training.checkpoints import (
    log_entry,
    photo_arguments,
    photo_loaders,
    resume_epoch,
    save_checkpoint,
)
from services.factory.training.correspondence_net import COORD_SCALE, INPUT_HW, STRIDE, CorrespondenceNet
from services.factory.training.dense_targets import FRONT, VALID, X, dense_targets
from services.factory.training.landmark_net import LANDMARKS
from services.factory.training.train_landmarks import CALIBRATION_PHOTOS, augment, combined_landmarks
from services.factory.training.train_landmarks import Samples as LandmarkSamples
from services.factory.training.warm_start import load_folded_onnx
from services.pipeline.digitize import file_version
from services.pipeline.onnx_session import cpu_session

LANDMARK_MODEL = Path(__file__).resolve().parents[3] / "models" / "landmarks.onnx"
NLL_WEIGHT = 0.5
FRONT_WEIGHT = 0.5


@lru_cache(maxsize=1)
def landmark_session(path: str):
    """The landmark network, once per data-loading process, on one thread."""
    return cpu_session(path, 1)


def guide_heatmaps(image: np.ndarray, landmarks: Path) -> np.ndarray:
    """The landmark network's heatmaps ``(22, H/4, W/4) float32`` of a network-size photo
    ``(H, W, 3)`` (0-255): what the correspondence network is given beside the photo."""
    x = (np.asarray(image, np.float32) / 255.0).transpose(2, 0, 1)[None]
    return landmark_session(str(landmarks)).run(None, {"image": x})[0][0]


class Samples(LandmarkSamples):
    """The photos with the landmark network's heatmaps and their dense targets ``(4, H, W)``;
    augmented in training (the landmark network's augmentation), letterboxed for validation."""

    def __init__(self, splits: list[DatasetSplit], train: bool, landmarks: Path, seed: int = 0) -> None:
        super().__init__(splits, train, seed)
        self.landmarks = landmarks

    def __getitem__(self, k: int):
        split, i = self.items[k]
        sample = split[i]
        image, maps = sample["image"], dense_targets(sample)
        if self.train:
            rng = np.random.default_rng([self.seed, self.epoch, k])
            a = augment(image, sample["segmentation"], combined_landmarks(sample), rng, maps)
            image, maps = a.image, a.maps
            if a.flipped:  # the templates are symmetric about X = 0: a mirrored photo shows -X
                maps[..., X] = -maps[..., X]
        else:
            from services.pipeline.landmarks import letterbox

            image, box = letterbox(image, INPUT_HW)
            m = np.float32([[box.scale, 0, box.offset_x], [0, box.scale, box.offset_y]])
            maps = cv2.warpAffine(maps, m, INPUT_HW[::-1], flags=cv2.INTER_NEAREST, borderValue=0)
        return (
            torch.from_numpy(image.transpose(2, 0, 1).astype(np.float32) / 255.0),
            torch.from_numpy(guide_heatmaps(image, self.landmarks)),
            torch.from_numpy(np.ascontiguousarray(maps.transpose(2, 0, 1))),
        )


def predict_full(model: CorrespondenceNet, image: torch.Tensor, heatmaps: torch.Tensor) -> torch.Tensor:
    """The network's output upsampled to the input ``(b, 4, H, W)``, as the pipeline reads it."""
    return F.interpolate(model(image, heatmaps), size=INPUT_HW, mode="bilinear", align_corners=False)


def losses(model, batch):
    """L1 on the position, the Laplace negative log-likelihood (which learns the confidence),
    and the side's cross-entropy, over the garment pixels."""
    image, heatmaps, target = batch
    out = predict_full(model, image, heatmaps)
    valid = target[:, VALID] > 0
    n = valid.sum().clamp(min=1)
    err = (out[:, :2] - target[:, :2]).abs().sum(1)
    log_scale = out[:, 2].clamp(-8, 4)
    l1 = (err * valid).sum() / n
    nll = NLL_WEIGHT * ((err.detach() * torch.exp(-log_scale) + 2 * log_scale) * valid).sum() / n
    sided = valid & (target[:, FRONT] >= 0)
    side = (
        FRONT_WEIGHT
        * F.binary_cross_entropy_with_logits(out[:, 3][sided], target[:, FRONT][sided], reduction="sum")
        / sided.sum().clamp(min=1)
    )
    return l1 + nll + side, l1.item(), nll.item(), side.item()


@torch.no_grad()
def validate(model, loader) -> dict:
    """Mean position error in metres over garment pixels, over the most confident half of each
    photo's, and the side's accuracy."""
    model.eval()
    errors, confident, right, sided = [], [], 0, 0
    for image, heatmaps, target in loader:
        out = predict_full(model, image, heatmaps)
        for b in range(len(image)):
            valid = target[b, VALID] > 0
            if not valid.any():
                continue
            e = (out[b, :2] - target[b, :2]).norm(dim=0)[valid] * COORD_SCALE
            scale = out[b, 2][valid]
            errors.append(float(e.mean()))
            confident.append(float(e[scale <= scale.median()].mean()))
            s = valid & (target[b, FRONT] >= 0)
            right += int(((out[b, 3][s] > 0).float() == target[b, FRONT][s]).sum())
            sided += int(s.sum())
    model.train()
    return {
        "error_m": float(np.mean(errors)),
        "confident_error_m": float(np.mean(confident)),
        "side_accuracy": right / max(sided, 1),
    }


def export_onnx(model: CorrespondenceNet, path: Path) -> float:
    """Write the ONNX file and return the largest difference from torch on a random batch."""
    model.to(memory_format=torch.contiguous_format)
    h, w = INPUT_HW[0] // STRIDE, INPUT_HW[1] // STRIDE
    inputs = {"image": torch.rand(1, 3, *INPUT_HW), "heatmaps": torch.rand(1, LANDMARKS, h, w)}
    return write_onnx(model, inputs, path, ["dense"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    photo_arguments(parser, "models/correspondence.onnx", "build/correspondence", 6)
    parser.add_argument("--landmarks", default=str(LANDMARK_MODEL), help="the landmark network that guides it")
    parser.add_argument("--limit", type=int, default=0, help="train on the first N samples of each split (0: all)")
    parser.add_argument(
        "--init",
        type=Path,
        default=None,
        help="an ONNX file of this network to go on training from (a new landmark network's heatmaps)",
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    splits = [DatasetSplit(Path(d), "train") for d in args.data] + [DatasetSplit(Path(args.val), "val")]
    train = Samples(splits[:-1], train=True, landmarks=Path(args.landmarks))
    if args.limit:
        train.items = [(s, i) for s, i in train.items if i < args.limit]
    val = Samples(splits[-1:], train=False, landmarks=Path(args.landmarks))
    loader, val_loader = photo_loaders(train, val, args.batch)
    model = CorrespondenceNet(args.width).to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=args.lr, total_steps=args.epochs * len(loader), pct_start=0.1
    )
    settings = {k: v for k, v in vars(args).items() if k not in ("out", "work", "threads")}
    settings["landmarks"] = file_version(Path(args.landmarks))  # a new landmark network is a new run
    start_epoch, run = resume_epoch(work, model, opt, sched, splits, settings)
    if start_epoch == 0 and args.init is not None:
        picks = np.linspace(0, len(train) - 1, CALIBRATION_PHOTOS).astype(int)
        images, heatmaps, _ = zip(*(train[int(k)] for k in picks), strict=True)
        load_folded_onnx(model, args.init, (torch.stack(images), torch.stack(heatmaps)))
        print(f"starting from {args.init}")
    log = (work / "log.jsonl").open("a")
    for epoch in range(start_epoch, args.epochs):
        train.epoch = epoch
        t0, sums, n = time.perf_counter(), np.zeros(4), 0
        bar = tqdm(loader, desc=f"epoch {epoch + 1}", unit="batch", disable=None, leave=False)
        for image, heatmaps, target in bar:
            batch = (image.contiguous(memory_format=torch.channels_last), heatmaps, target)
            loss, l1, nll, side = losses(model, batch)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            sums += (loss.item(), l1, nll, side)
            n += 1
        metrics = validate(model, val_loader)
        entry = {
            "epoch": epoch,
            "loss": sums[0] / n,
            "l1": sums[1] / n,
            "nll": sums[2] / n,
            "side": sums[3] / n,
            **{f"val_{k}": v for k, v in metrics.items()},
            "seconds": round(time.perf_counter() - t0, 1),
        }
        log_entry(log, entry)
        save_checkpoint(work / "checkpoint.pt", model, opt, sched, epoch=epoch, run=run)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    diff = export_onnx(model, Path(args.out))
    print(f"exported {args.out}; ONNX vs torch max difference {diff:.2e}")


if __name__ == "__main__":
    main()
