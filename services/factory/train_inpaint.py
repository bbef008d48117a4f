"""Train the inpainting network on synthetic atlases with real hole shapes; export to ONNX.

Ground truth: the atlases of the synthetic samples' textures (regenerated from their specs,
512x512). Holes: the generator's own visibility maps, i.e. the front-facing texels a photo
did not show (arms, hair, folds), taken from other samples of the same garment. Training
works on 128x128 crops inside one panel, cut from the input prepared exactly as the pipeline
prepares the whole panel (other panels and gaps pre-filled from the panel's nearest known
texels, the candidate fills searched over the whole panel).

Usage: ``python -m services.factory.train_inpaint --data DIR --out models/inpaint.onnx
[--steps N] [--work build/inpaint]``; resumes from ``--work/checkpoint.pt``, logs one JSON line
per round of steps to ``--work/log.jsonl``.
"""

import argparse
import time
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.nn import functional as F

from api_schemas.garments import GarmentType
from services.factory.dataset import DatasetSplit
from services.factory.image_metrics import psnr
from services.factory.inpaint_net import InpaintNet, blend
from services.factory.training import load_checkpoint, log_entry, save_checkpoint
from services.pipeline.inpaint import fill_from_nearest, inpaint_classical, network_input
from services.pipeline.views import canonical_views

ATLAS = 512
MASK_ATLAS = 256  # hole shapes are taken at this resolution (the photos are small)
CROP = 128
CROPS_PER_ATLAS = 4


def hole_bank(split: DatasetSplit, count: int) -> dict[GarmentType, np.ndarray]:
    """Real hole shapes per garment ``(k, 256, 256) bool``: front-facing texels unseen."""
    bank: dict[GarmentType, list[np.ndarray]] = {g: [] for g in GarmentType}
    for i in range(min(count, len(split))):
        sample = split[i]
        for g in sample["landmarks"]:
            g = GarmentType(g)
            views = canonical_views(g, MASK_ATLAS)
            seen = cv2.morphologyEx(split.visibility(sample, g, MASK_ATLAS).astype(np.uint8), cv2.MORPH_CLOSE,
                                    np.ones((3, 3), np.uint8)).astype(bool)
            holes = views.seen["front"] & (views.panel >= 0) & ~seen
            if 0.02 < holes.sum() / max((views.seen["front"] & (views.panel >= 0)).sum(), 1) < 0.6:
                bank[g].append(holes)
    return {g: np.array(v) for g, v in bank.items() if v}


def prepare(atlas: np.ndarray, holes: np.ndarray, panel: np.ndarray, p: int, window: tuple[int, int, int]) -> np.ndarray:
    """The network input ``(CROP, CROP, 7) float32`` of the square ``window`` (y, x, side)
    of panel ``p``, cut from the input of the box around the whole panel and the window, as
    the pipeline builds it: everything outside the panel and the holes filled from the
    panel's nearest known texel, the candidate fills, and the hole mask."""
    y, x, side = window
    ys, xs = np.nonzero(panel == p)
    y0, y1 = min(ys.min(), y), max(ys.max() + 1, y + side)
    x0, x1 = min(xs.min(), x), max(xs.max() + 1, x + side)
    inside = panel[y0:y1, x0:x1] == p
    hole = holes[y0:y1, x0:x1] & inside
    known = inside & ~hole
    full = network_input(fill_from_nearest(atlas[y0:y1, x0:x1], known), hole, known)
    return full[y - y0 : y - y0 + side, x - x0 : x - x0 + side]


class Crops(torch.utils.data.Dataset):
    """Crops from the atlases of ``split``'s garments, holes from ``bank``; deterministic
    per (seed, epoch, index)."""

    def __init__(self, split: DatasetSplit, bank: dict[GarmentType, np.ndarray], seed: int, epoch_size: int) -> None:
        self.split, self.bank, self.seed, self.epoch_size, self.epoch = split, bank, seed, epoch_size, 0
        self.items = [(i, GarmentType(g)) for i, r in enumerate(split.records) for g in r.garments if GarmentType(g) in bank]

    def __len__(self) -> int:
        return self.epoch_size

    def __getitem__(self, k: int):
        rng = np.random.default_rng([self.seed, self.epoch, k])
        i, g = self.items[int(rng.integers(len(self.items)))]
        truth = self.split.atlas(i, g, ATLAS)
        panel = canonical_views(g, ATLAS).panel
        inputs, targets, weights = [], [], []
        for _ in range(CROPS_PER_ATLAS):
            holes = self.bank[g][int(rng.integers(len(self.bank[g])))]
            holes = cv2.resize(holes.astype(np.uint8), (ATLAS, ATLAS), interpolation=cv2.INTER_NEAREST)
            r = int(rng.integers(0, 3))
            if r:  # vary the hole sizes a little
                op = cv2.dilate if rng.random() < 0.5 else cv2.erode
                holes = op(holes, np.ones((2 * r + 1, 2 * r + 1), np.uint8))
            holes = holes.astype(bool)
            for _ in range(20):  # a crop with enough of one panel and some holes in it
                y, x = (int(v) for v in rng.integers(0, ATLAS - CROP, 2))
                pc = panel[y : y + CROP, x : x + CROP]
                ids, counts = np.unique(pc[pc >= 0], return_counts=True)
                if not len(ids):
                    continue
                p = int(ids[counts.argmax()])
                hc = holes[y : y + CROP, x : x + CROP] & (pc == p)
                if counts.max() > 0.4 * CROP * CROP and 0.03 < hc.mean() < 0.5:
                    break
            inputs.append(prepare(truth, holes, panel, p, (y, x, CROP)))
            targets.append(truth[y : y + CROP, x : x + CROP].astype(np.float32) / 255.0)
            weights.append((pc == p).astype(np.float32))
        return (torch.from_numpy(np.stack(inputs).transpose(0, 3, 1, 2)),
                torch.from_numpy(np.stack(targets).transpose(0, 3, 1, 2)),
                torch.from_numpy(np.stack(weights)[:, None]))


def collate(batch):
    return tuple(torch.cat(parts) for parts in zip(*batch))


def selection_loss(alpha: torch.Tensor, inputs: torch.Tensor, target: torch.Tensor, hole: torch.Tensor) -> torch.Tensor:
    """Cross-entropy of ``alpha (b, 1, h, w)`` against which of the two fills is nearer the
    truth at each hole texel, weighted by how much nearer (texels where they agree do not
    count) and normalised per crop, so that a crop counts the same whatever its colours, as
    in the mean PSNR. Trained through the blend instead (squared error, or its log), the
    weight saturated at "copy" everywhere: the copy is exact on so many crops that the
    sigmoid's vanishing slope then hid the texels where diffusion is better."""
    copy, diffused = inputs[:, :3], inputs[:, 3:6]
    gap = (((copy - target) ** 2).sum(1, keepdim=True) - ((diffused - target) ** 2).sum(1, keepdim=True)) * hole
    weight = gap.abs()
    total = weight.sum(dim=(1, 2, 3), keepdim=True)
    label = (gap < 0).float()  # the copy is nearer
    bce = F.binary_cross_entropy(alpha.clamp(1e-6, 1 - 1e-6), label, reduction="none")
    per_crop = (bce * weight / total.clamp(min=1e-12)).sum(dim=(1, 2, 3))
    counted = (total.flatten() > 1e-8).float()
    return (per_crop * counted).sum() / counted.sum().clamp(min=1)


@torch.no_grad()
def validate(model: InpaintNet, batches: list) -> dict:
    """Hole PSNR of the network and of the classical Navier-Stokes and offset fills on fixed
    validation crops (the classical fills see the crop only, the network's candidates the
    whole panel: a training monitor, ``eval_texture`` compares them fairly)."""
    model.eval()
    ours, classical = [], {"ns": [], "offset": []}
    for inputs, target, weight in batches:
        out = blend(inputs, model(inputs)).numpy()
        for b in range(len(inputs)):
            hole = (inputs[b, 6].numpy() > 0.5) & (weight[b, 0].numpy() > 0)
            gt = (target[b].numpy().transpose(1, 2, 0) * 255).round().astype(np.uint8)
            pred = (out[b].transpose(1, 2, 0) * 255).round().astype(np.uint8)
            crop = (inputs[b, :3].numpy().transpose(1, 2, 0) * 255).round().astype(np.uint8)
            panel = np.where(weight[b, 0].numpy() > 0, 0, -1).astype(np.int16)
            ours.append(psnr(pred, gt, hole))
            for method, scores in classical.items():
                scores.append(psnr(inpaint_classical(crop, hole, panel, method), gt, hole))
    model.train()
    return {"val_hole_psnr": float(np.nanmean(ours)),
            **{f"val_hole_psnr_{m}": float(np.nanmean(v)) for m, v in classical.items()}}


def export_onnx(model: InpaintNet, path: Path) -> float:
    """Write the ONNX file (any size, multiples of 8) and return the largest difference from
    torch on a random input."""
    import onnxruntime as ort

    model.eval()
    x = torch.rand(1, 7, 96, 136)
    x[:, 6] = (x[:, 6] > 0.7).float()
    axes = {2: "height", 3: "width"}
    torch.onnx.export(model, (x,), str(path), input_names=["input"], output_names=["alpha"],
                      opset_version=17, dynamic_axes={"input": axes, "alpha": axes}, dynamo=False)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    with torch.no_grad():
        ref = model(x).numpy()
    return float(np.abs(session.run(None, {"input": x.numpy()})[0] - ref).max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", required=True, help="dataset dir with train and val splits")
    parser.add_argument("--out", default="models/inpaint.onnx")
    parser.add_argument("--work", default="build/inpaint")
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--round", type=int, default=150, help="steps between validation and checkpoint")
    parser.add_argument("--batch", type=int, default=4, help="atlases per batch (4 crops each)")
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--width", type=int, default=16)
    parser.add_argument("--masks", type=int, default=1500, help="photos to take hole shapes from")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    train_split, val_split = DatasetSplit(Path(args.data), "train"), DatasetSplit(Path(args.data), "val")
    bank_path = work / "holes.npz"
    if bank_path.exists():
        with np.load(bank_path) as a:
            bank = {GarmentType(k): np.unpackbits(a[k], axis=-1)[..., :MASK_ATLAS].astype(bool) for k in a.files}
    else:
        bank = hole_bank(train_split, args.masks)
        np.savez_compressed(bank_path, **{g.value: np.packbits(m, axis=-1) for g, m in bank.items()})
    print({g.value: len(m) for g, m in bank.items()}, flush=True)
    val_bank = hole_bank(val_split, 100)
    val = Crops(val_split, val_bank, seed=1, epoch_size=16)
    val_batches = [collate([val[k] for k in range(j, j + 4)]) for j in range(0, 16, 4)]
    model = InpaintNet(args.width)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=args.steps, pct_start=0.05)
    step = 0
    ckpt = work / "checkpoint.pt"
    progress = load_checkpoint(ckpt, model, opt, sched)
    if progress is not None:
        step = progress["step"]
        print(f"resumed at step {step}", flush=True)
    train = Crops(train_split, bank, seed=0, epoch_size=args.round * args.batch)
    log = (work / "log.jsonl").open("a")
    while step < args.steps:
        train.epoch = step // args.round
        loader = torch.utils.data.DataLoader(train, batch_size=args.batch, shuffle=False, num_workers=1,
                                             collate_fn=collate)
        t0, total, n = time.perf_counter(), 0.0, 0
        for inputs, target, weight in loader:
            if step >= args.steps:
                break
            loss = selection_loss(model(inputs), inputs, target, inputs[:, 6:7] * weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            step += 1
            total, n = total + loss.item(), n + 1
        entry = {"step": step, "loss": total / max(n, 1), **validate(model, val_batches),
                 "seconds": round(time.perf_counter() - t0, 1)}
        log_entry(log, entry)
        save_checkpoint(ckpt, model, opt, sched, step=step)
    diff = export_onnx(model, Path(args.out))
    print(f"exported {args.out}; ONNX vs torch max difference {diff:.2e}")


if __name__ == "__main__":
    main()
