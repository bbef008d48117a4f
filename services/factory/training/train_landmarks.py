"""Train the landmark + parsing network on synthetic data, export it to ONNX.

Usage: ``python -m services.factory.training.train_landmarks --data DIR [--data DIR ...] --val DIR
--out models/landmarks.onnx [--epochs N] [--work build/landmarks]``. Resumes from the
checkpoint in ``--work`` when it is of the same run (data and settings), else starts afresh;
logs one JSON line per epoch to ``--work/log.jsonl``.
"""

import argparse
import time
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
import torch
from torch.nn import functional as F
from tqdm import tqdm

from api_schemas.garments import (
    CATEGORY_CLASS,
    CATEGORY_TYPES,
    Category,
    GarmentType,
    SegmentationClass,
    flip_permutation,
)
from services.factory.synth.dataset import DatasetSplit
from services.factory.training.checkpoints import export_onnx as write_onnx
from services.factory.training.checkpoints import (
    log_entry,
    photo_arguments,
    photo_loaders,
    resume_epoch,
    save_checkpoint,
)
from services.factory.training.landmark_net import INPUT_HW, LANDMARKS, STRIDE, LandmarkNet
from services.factory.training.warm_start import load_folded_onnx, onnx_outputs
from services.pipeline.landmarks import CHANNELS, LETTERBOX_FILL, SOFT_ARGMAX_BETA

SIGMA = 1.5  # heatmap Gaussian, in heatmap cells
GARMENT_CROP_ZOOM = 1.8  # garment_frame's largest zoom over the photo fitted whole
COORD_WEIGHT = 10.0
TYPE_WEIGHT = 0.5
PRESENT_WEIGHT = 0.5
CALIBRATION_PHOTOS = 256  # for the batch norms of a network started from an ONNX file
# --train-only: the network's parts by name
PARTS = {"type": ("type_features", "type_logits"), "presence": ("present_features", "present_logits")}
CATEGORIES = tuple(Category)  # the type targets' order, and the type logits' groups
TARGET_CLASSES = torch.tensor([int(c) for c in CATEGORY_CLASS.values()])
NOT_OTHER = [int(c) for c in SegmentationClass if c is not SegmentationClass.other]


def combined_landmarks(sample: dict) -> np.ndarray:
    """All 22 landmarks ``(22, 3)`` of a sample; garments that are not targets get v = 0."""
    out = np.zeros((LANDMARKS, 3))
    for g, pts in sample["landmarks"].items():
        out[CHANNELS[GarmentType(g).category]] = pts
    return out


def type_targets(sample: dict) -> np.ndarray:
    """``(2,)`` index of the target's type within its category's types, -1 without a target."""
    out = np.full(len(CATEGORIES), -1, np.int64)
    for g in sample["landmarks"]:
        t = GarmentType(g)
        out[CATEGORIES.index(t.category)] = CATEGORY_TYPES[t.category].index(t)
    return out


def type_groups() -> list[slice]:
    """The type logits' slice of each category, in ``CATEGORIES`` order."""
    out, start = [], 0
    for c in CATEGORIES:
        out.append(slice(start, start + len(CATEGORY_TYPES[c])))
        start += len(CATEGORY_TYPES[c])
    return out


def flip_combined(points: np.ndarray, width: int) -> np.ndarray:
    out = points.copy()
    for g, sl in CHANNELS.items():
        out[sl] = points[sl][flip_permutation(g)]
    out[:, 0] = width - out[:, 0]
    return out


class Augmented(NamedTuple):
    image: np.ndarray  # (H, W, 3) uint8 at the network's input size
    segmentation: np.ndarray  # (H, W) uint8
    points: np.ndarray  # (22, 3)
    maps: np.ndarray | None  # (H, W, c) float32, warped as the segmentation, 0 outside the photo
    flipped: bool  # mirrored left-right (the caller mirrors what the maps' values mean)


def augment(image, seg, points, rng, maps: np.ndarray | None = None, garment_crops: float = 0.0) -> Augmented:
    """Random crop/scale/rotation (a quarter zoomed in past the frame, ``garment_crops`` of the
    photos framed on one garment: :func:`garment_frame`), flip with the landmark swap, colour
    jitter, blur, noise, JPEG artefacts and random erasing; the photo ends at the network's input
    size. ``maps (h, w, c) float32`` (dense targets) follow the segmentation."""
    H, W = INPUT_HW
    h, w = image.shape[:2]
    bands = 0
    if garment_crops and rng.random() < garment_crops:
        center, scale, bands = garment_frame(points, rng, (h, w))
        angle = rng.uniform(-5, 5)
    else:
        # A quarter of the photos zoomed in past the frame: crops that cut the body, as shops crop.
        zoom = rng.uniform(1.25, 1.7) if rng.random() < 0.25 else rng.uniform(0.75, 1.25)
        scale = zoom * min(H / h, W / w)
        angle = rng.uniform(-15, 15)
        center = np.array([w / 2, h / 2]) + rng.uniform(-0.08, 0.08, 2) * [w, h]
    m = cv2.getRotationMatrix2D(tuple(center), angle, scale)
    m[:, 2] += np.array([W / 2, H / 2]) - center
    image = cv2.warpAffine(
        image, m, (W, H), flags=cv2.INTER_LINEAR, borderValue=tuple(int(v) for v in rng.integers(0, 256, 3))
    )
    seg = cv2.warpAffine(seg, m, (W, H), flags=cv2.INTER_NEAREST, borderValue=0)
    if maps is not None:
        maps = cv2.warpAffine(maps, m, (W, H), flags=cv2.INTER_NEAREST, borderValue=0).reshape(H, W, -1)
    pts = points.copy()
    pts[:, :2] = points[:, :2] @ m[:, :2].T + m[:, 2]
    outside = (pts[:, 0] < 0) | (pts[:, 0] >= W) | (pts[:, 1] < 0) | (pts[:, 1] >= H)
    if bands:  # a square photo letterboxed as the pipeline does (the image's bands come last)
        seg[:bands], seg[H - bands :] = 0, 0
        if maps is not None:
            maps[:bands], maps[H - bands :] = 0, 0
        outside |= (pts[:, 1] < bands) | (pts[:, 1] >= H - bands)
    pts[outside, 2] = 0
    flipped = bool(rng.random() < 0.5)
    if flipped:
        image, seg = image[:, ::-1], seg[:, ::-1]
        pts = flip_combined(pts, W)
        maps = None if maps is None else np.ascontiguousarray(maps[:, ::-1])
    img = image.astype(np.float32)
    img = img * rng.uniform(0.7, 1.3) + rng.uniform(-25, 25)  # contrast, brightness
    gray = img.mean(axis=2, keepdims=True)
    img = gray + (img - gray) * rng.uniform(0.6, 1.4)  # saturation
    img = img * rng.uniform(0.9, 1.1, 3)  # white balance
    if rng.random() < 0.3:
        img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.3, 1.2))
    img += rng.normal(0, rng.uniform(0, 6), img.shape)
    img = np.clip(img, 0, 255).astype(np.uint8)
    if rng.random() < 0.4:
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(25, 90))])
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if rng.random() < 0.3:  # random erasing
        eh, ew = int(rng.uniform(0.1, 0.3) * H), int(rng.uniform(0.1, 0.3) * W)
        y0, x0 = int(rng.integers(0, H - eh)), int(rng.integers(0, W - ew))
        img[y0 : y0 + eh, x0 : x0 + ew] = rng.integers(0, 256, (eh, ew, 3))
    if bands:  # white and clean: the pipeline pads the photo after its camera and JPEG
        img[:bands], img[H - bands :] = LETTERBOX_FILL, LETTERBOX_FILL
    return Augmented(np.ascontiguousarray(img), np.ascontiguousarray(seg), pts, maps, flipped)


def garment_frame(points: np.ndarray, rng, photo_hw: tuple[int, int]) -> tuple[np.ndarray, float, int]:
    """A shop's framing of one garment of the photo's ``points (22, 3)``: the centre and scale
    (photo to network input) that fit one category's visible landmarks with a margin of 3-20 %
    of their extent on each side, zoomed in at most ``GARMENT_CROP_ZOOM`` (the photos are
    rendered at the input's size: more would blur them, and real close-ups are sharp), and the
    height of the white bands: those of a square photo letterboxed for half of the framings, else
    0. Real shop photos frame the product: FashionAI trousers start at 0.21 of the height at the
    median (ours at 0.45) and blouses fill 0.62 of it (ours 0.37), and on such crops the waist
    points fell to the middle of the trousers. A photo with no such category is fitted whole."""
    H, W = INPUT_HW
    h, w = photo_hw
    shown = [c for c in CATEGORIES if (points[CHANNELS[c], 2] > 0).sum() >= 3]
    if not shown:
        return np.array([w / 2, h / 2]), min(H / h, W / w), 0
    sl = CHANNELS[shown[int(rng.integers(len(shown)))]]
    xy = points[sl][points[sl, 2] > 0, :2]
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    extent = np.maximum(hi - lo, 4.0) * (1 + 2 * rng.uniform(0.03, 0.2))
    bands = (H - W) // 2 if rng.random() < 0.5 else 0
    scale = min((H - 2 * bands) / extent[1], W / extent[0], GARMENT_CROP_ZOOM * min(H / h, W / w))
    center = (lo + hi) / 2 + rng.uniform(-0.05, 0.05, 2) * extent
    return center, float(scale), bands


def heatmap_targets(points: np.ndarray) -> np.ndarray:
    """Gaussian heatmaps ``(22, H/4, W/4)`` for every landmark with visibility > 0."""
    h, w = INPUT_HW[0] // STRIDE, INPUT_HW[1] // STRIDE
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    out = np.zeros((LANDMARKS, h, w), np.float32)
    for i, (x, y, v) in enumerate(points):
        if v > 0:
            cx, cy = x / STRIDE, y / STRIDE
            out[i] = np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * SIGMA**2))
    return out


class Samples(torch.utils.data.Dataset):
    def __init__(self, splits: list[DatasetSplit], train: bool, seed: int = 0, garment_crops: float = 0.0) -> None:
        self.items = [(s, i) for s in splits for i in range(len(s))]
        self.train, self.seed, self.epoch = train, seed, 0
        self.garment_crops = garment_crops

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, k: int):
        split, i = self.items[k]
        sample = split[i]
        image, seg, pts = sample["image"], sample["segmentation"], combined_landmarks(sample)
        if self.train:
            rng = np.random.default_rng([self.seed, self.epoch, k])
            image, seg, pts = augment(image, seg, pts, rng, garment_crops=self.garment_crops)[:3]
        else:
            from services.pipeline.landmarks import letterbox

            image, box = letterbox(image, INPUT_HW)
            seg, _ = letterbox(np.repeat(seg[..., None], 3, 2), INPUT_HW, fill=0)
            seg = seg[..., 0]
            pts = pts.copy()
            pts[:, :2] = pts[:, :2] * box.scale + [box.offset_x, box.offset_y]
        return (
            torch.from_numpy(image.transpose(2, 0, 1).astype(np.float32) / 255.0),
            torch.from_numpy(heatmap_targets(pts)),
            torch.from_numpy(seg.astype(np.int64)),
            torch.from_numpy(pts.astype(np.float32)),
            torch.from_numpy(type_targets(sample)),
        )


def soft_argmax(heat: torch.Tensor) -> torch.Tensor:
    """Expected peak ``(b, k, 2)`` x, y in heatmap cells (cell centres at +0.5)."""
    b, k, h, w = heat.shape
    p = torch.softmax(SOFT_ARGMAX_BETA * heat.flatten(2), -1).view(b, k, h, w)
    xs = torch.arange(w, dtype=heat.dtype) + 0.5
    ys = torch.arange(h, dtype=heat.dtype) + 0.5
    return torch.stack([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], -1)


def type_loss(types: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Cross-entropy within each category's logits, over the photos that have its target."""
    total = types.new_zeros(())
    for k, sl in enumerate(type_groups()):
        has = targets[:, k] >= 0
        if has.any():
            total = total + F.cross_entropy(types[has, sl], targets[has, k])
    return total


def present_loss(present: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy of the presence logits ``(b, 2)``: a category is present where the
    photo has its target (``targets (b, 2)`` type index, -1 without)."""
    return F.binary_cross_entropy_with_logits(present, (targets >= 0).to(present.dtype))


def parse_loss(parse: torch.Tensor, seg: torch.Tensor, other_miss: float = 0.0) -> torch.Tensor:
    """Cross-entropy of the parse logits ``(b, 6, h, w)`` against ``seg`` ``(b, H, W)`` at input
    resolution (as the pipeline upsamples them: sharp edges), plus ``other_miss`` times the mean
    ``-log(1 - p(other))`` over target-garment pixels. On real photos an unfamiliar target falls
    into ``other`` (a refused or holed garment) far more often than the reverse: the extra term
    makes that error the dearer one."""
    logits = F.interpolate(parse, size=INPUT_HW, mode="bilinear", align_corners=False)
    ce = F.cross_entropy(logits, seg)
    if other_miss == 0:
        return ce
    target = torch.isin(seg, TARGET_CLASSES)
    if not target.any():
        return ce
    log_p = F.log_softmax(logits, 1)
    not_other = torch.logsumexp(log_p[:, NOT_OTHER], 1)
    return ce - other_miss * not_other[target].mean()


def absent_peak_loss(heat: torch.Tensor, type_target: torch.Tensor) -> torch.Tensor:
    """Mean squared peak of the heatmaps ``(b, 22, h, w)`` of the categories a photo has no
    target of (``type_target (b, 2)`` -1), 0 without any. ``auto`` finds a category by the
    median peak of its heatmaps; the heatmap MSE barely costs a peak of 0.5 on a dress (a few
    cells of thousands), so a dress's bodice or a skirt is found as a top or shorts."""
    peaks = heat.flatten(2).amax(-1)  # (b, 22)
    absent = torch.zeros_like(peaks, dtype=torch.bool)
    for k, c in enumerate(CATEGORIES):
        absent[:, CHANNELS[c]] = (type_target[:, k] < 0)[:, None]
    return (peaks[absent] ** 2).mean() if absent.any() else peaks.new_zeros(())


def losses(model, batch, other_miss: float = 0.0, absent_peak: float = 0.0):
    """Heatmap MSE on both stages, the parse loss (:func:`parse_loss`), and an L1 loss on the
    soft-argmax of the refined heatmaps: the MSE alone starts from flat maps and learns the
    peaks slowly, the coordinate term pulls them to the right place from the first steps. The
    type cross-entropy and the presence loss (:func:`present_loss`) are added at ``TYPE_WEIGHT``
    and ``PRESENT_WEIGHT`` and counted together, the absent categories' peaks
    (:func:`absent_peak_loss`, refined stage) at ``absent_peak`` and counted in the heatmap term."""
    image, heat, seg, pts, type_target = batch
    h1, h2, parse, types, present = model(image, intermediate=True)
    hm = 100.0 * (F.mse_loss(h1, heat) + F.mse_loss(h2, heat))
    if absent_peak:
        hm = hm + absent_peak * absent_peak_loss(h2, type_target)
    ce = parse_loss(parse, seg, other_miss)
    vis = (pts[..., 2] > 0).float()
    err = (soft_argmax(h2) - pts[..., :2] / STRIDE).abs().sum(-1)
    scale = INPUT_HW[1] / STRIDE
    coord = COORD_WEIGHT * (err * vis).sum() / vis.sum().clamp(min=1) / scale
    kind = TYPE_WEIGHT * type_loss(types, type_target) + PRESENT_WEIGHT * present_loss(present, type_target)
    return hm + ce + coord + kind, hm.item(), ce.item(), coord.item(), kind.item()


@torch.no_grad()
def validate(model, loader) -> dict:
    """Normalised error of visible landmarks (decoded as in the pipeline, input pixels), parse
    mIoU, type accuracy and presence accuracy (each category, logit > 0)."""
    from services.pipeline.landmarks import decode_heatmaps

    model.eval()
    errors, inter, union, right, count, present_right = [], np.zeros(6), np.zeros(6), 0, 0, 0
    for image, _, seg, pts, type_target in loader:
        heat, parse, types, present = model(image)
        present_right += int(((present > 0) == (type_target >= 0)).sum())
        for k, sl in enumerate(type_groups()):
            has = type_target[:, k] >= 0
            right += int((types[has, sl].argmax(1) == type_target[has, k]).sum())
            count += int(has.sum())
        labels = F.interpolate(parse, size=INPUT_HW, mode="bilinear", align_corners=False).argmax(1).numpy()
        for b in range(len(image)):
            xy, _ = decode_heatmaps(heat[b].numpy(), STRIDE)
            p = pts[b].numpy()
            vis = p[:, 2] == 2
            d = (xy[vis] - p[vis, :2]) / [INPUT_HW[1], INPUT_HW[0]]
            errors += list(np.linalg.norm(d, axis=1))
            for c in range(6):
                a, t = labels[b] == c, seg[b].numpy() == c
                inter[c] += (a & t).sum()
                union[c] += (a | t).sum()
    model.train()
    iou = inter / np.maximum(union, 1)
    return {
        "ne": float(np.mean(errors)),
        "miou": float(iou.mean()),
        "iou": iou.round(4).tolist(),
        "type_accuracy": right / max(count, 1),
        "present_accuracy": present_right / max(len(loader.dataset) * len(CATEGORIES), 1),
    }


def train_only(model: LandmarkNet, part: str | None) -> list[torch.nn.Parameter]:
    """Put ``model`` in training mode with only the modules of ``PARTS[part]`` learning (all of
    it for None) and return their parameters. The other modules are frozen in eval mode, their
    batch norms included, so the network computes their outputs as it started: a round that
    trains the type head alone leaves the heatmaps and the parse exactly as shipped.

    Raises ValueError for a part that is not in ``PARTS``."""
    if part is not None and part not in PARTS:
        raise ValueError(f"unknown part {part!r}: one of {sorted(PARTS)}")
    model.train()
    learning = []
    for name, module in model.named_children():
        learns = part is None or name in PARTS[part]
        module.train(learns)
        for param in module.parameters():
            param.requires_grad_(learns)
        learning += list(module.parameters()) if learns else []
    return learning


def export_onnx(model: LandmarkNet, path: Path) -> float:
    """Write the ONNX file and return the largest difference from torch on a random batch."""
    model.to(memory_format=torch.contiguous_format)
    return write_onnx(model, {"image": torch.rand(1, 3, *INPUT_HW)}, path, ["heatmaps", "parse", "types", "present"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    photo_arguments(parser, "models/landmarks.onnx", "build/landmarks", 12)
    parser.add_argument(
        "--restart-epochs",
        type=int,
        default=0,
        help="epochs after the one-cycle schedule, on a cosine from --restart-lr down to zero",
    )
    parser.add_argument("--restart-lr", type=float, default=5e-4)
    parser.add_argument(
        "--init",
        type=Path,
        default=None,
        help="an ONNX file of this network to go on training from (with --epochs 0: the restart only)",
    )
    parser.add_argument(
        "--other-miss",
        type=float,
        default=0.0,
        help="weight of the extra parse loss on target-garment pixels called other (parse_loss)",
    )
    parser.add_argument(
        "--absent-peak",
        type=float,
        default=0.0,
        help="weight of the squared heatmap peaks of categories a photo has no target of (absent_peak_loss)",
    )
    parser.add_argument(
        "--garment-crops",
        type=float,
        default=0.0,
        help="share of the training photos framed on one garment, as shops crop (garment_frame)",
    )
    parser.add_argument(
        "--train-only",
        choices=sorted(PARTS),
        default=None,
        help="train this part alone, the rest frozen as it starts (train_only); with --init",
    )
    args = parser.parse_args()
    if args.train_only and args.init is None:
        parser.error("--train-only needs --init: a frozen part must start trained")
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    splits = [DatasetSplit(Path(d), "train") for d in args.data] + [DatasetSplit(Path(args.val), "val")]
    train = Samples(splits[:-1], train=True, garment_crops=args.garment_crops)
    val = Samples(splits[-1:], train=False)
    loader, val_loader = photo_loaders(train, val, args.batch)
    # channels-last convolutions: 0.72 s a training step of 16 here, against 0.93 s.
    model = LandmarkNet(args.width).to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(train_only(model, args.train_only), lr=args.lr, weight_decay=1e-4)
    total = max(args.epochs * len(loader), 1)  # OneCycleLR needs a step even when only restarting
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=total, pct_start=0.1)
    settings = {k: v for k, v in vars(args).items() if k not in ("out", "work", "threads")}
    start_epoch, run = resume_epoch(work, model, opt, sched, splits, settings)
    if start_epoch == 0 and args.init is not None:
        # Batch-norm statistics of augmented training photos, as the first training saw them.
        picks = np.linspace(0, len(train) - 1, CALIBRATION_PHOTOS).astype(int)
        calibration = torch.stack([train[int(k)][0] for k in picks])
        if "present" in onnx_outputs(args.init):
            load_folded_onnx(model, args.init, calibration)
        else:  # a file of the network before its presence head: the head starts from the type head's
            head = [m for m in model.present_features.modules() if isinstance(m, torch.nn.Conv2d)]
            load_folded_onnx(model, args.init, calibration, fresh=(*head, model.present_logits))
            model.present_features.load_state_dict(model.type_features.state_dict())
        print(f"starting from {args.init}")
    log = (work / "log.jsonl").open("a")
    for epoch in range(start_epoch, args.epochs + args.restart_epochs):
        train.epoch = epoch
        train_only(model, args.train_only)  # validate() leaves every module in training mode
        t0, sums, n = time.perf_counter(), np.zeros(5), 0
        bar = tqdm(loader, desc=f"epoch {epoch + 1}", unit="batch", disable=None, leave=False)
        for k, batch in enumerate(bar):
            if epoch >= args.epochs:  # a warm restart: from the step alone, so resuming needs no state
                done = ((epoch - args.epochs) * len(loader) + k) / (args.restart_epochs * len(loader))
                for group in opt.param_groups:
                    group["lr"] = args.restart_lr * 0.5 * (1 + np.cos(np.pi * done))
            batch[0] = batch[0].contiguous(memory_format=torch.channels_last)
            loss, hm, ce, coord, kind = losses(model, batch, args.other_miss, args.absent_peak)
            opt.zero_grad()
            loss.backward()
            opt.step()
            if epoch < args.epochs:
                sched.step()
            sums += (loss.item(), hm, ce, coord, kind)
            bar.set_postfix(loss=f"{loss.item():.3f}", refresh=False)
            n += 1
        metrics = validate(model, val_loader)
        entry = {
            "epoch": epoch,
            "loss": sums[0] / n,
            "heatmap": sums[1] / n,
            "parse": sums[2] / n,
            "coord": sums[3] / n,
            "type": sums[4] / n,
            "val_ne": metrics["ne"],
            "val_miou": metrics["miou"],
            "val_type_accuracy": metrics["type_accuracy"],
            "val_present_accuracy": metrics["present_accuracy"],
            "seconds": round(time.perf_counter() - t0, 1),
        }
        log_entry(log, entry)
        save_checkpoint(work / "checkpoint.pt", model, opt, sched, epoch=epoch, run=run)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    diff = export_onnx(model, Path(args.out))
    print(f"exported {args.out}; ONNX vs torch max difference {diff:.2e}")


if __name__ == "__main__":
    main()
