"""Train the inpainting network on synthetic atlases with real hole shapes; export to ONNX.

Ground truth: the atlases of the synthetic samples' textures (regenerated from their specs,
512x512). Holes: the generator's own visibility maps, i.e. the front-facing texels a photo
did not show (arms, hair, folds), taken from other samples of the same garment. Training
works on 128x128 crops inside one panel, cut from the input prepared exactly as the pipeline
prepares the whole panel (other panels and gaps pre-filled from the panel's nearest known
texels, the candidate fills searched over the whole panel). The network learns, texel by texel,
which candidate is nearest the truth (:func:`selection_loss`).

Preparing a crop (searching the panel's offsets, making and scoring every candidate) costs
about as much as a training step on it, so the crops are made once, by several processes, into
``--work/crops-*.npz`` (uint8, resumable chunk by chunk), and training cycles through them
under the eight flips and rotations of the square.

Usage: ``python -m services.factory.training.train_inpaint --data DIR --out models/inpaint.onnx
[--steps N] [--crops N] [--work build/inpaint]``; resumes from ``--work/checkpoint.pt``, logs
one JSON line per round of steps to ``--work/log.jsonl``. The network is exported as float
ONNX into ``--work`` and shipped quantized to int8 (``services.factory.training.quantize``), calibrated
on the validation crops.
"""

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.nn import functional as F

from api_schemas.garments import GarmentType
from services.factory.evaluation.image_metrics import psnr
from services.factory.synth.dataset import DatasetSplit
from services.factory.training.checkpoints import export_onnx as write_onnx
from services.factory.training.checkpoints import load_checkpoint, log_entry, save_checkpoint
from services.factory.training.inpaint_net import InpaintNet, blend
from services.factory.training.quantize import quantize_onnx
from services.pipeline.candidates import COPIES, network_input
from services.pipeline.inpaint import fill_from_nearest, inpaint_classical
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
            seen = cv2.morphologyEx(
                split.visibility(sample, g, MASK_ATLAS).astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)
            ).astype(bool)
            holes = views.seen["front"] & (views.panel >= 0) & ~seen
            if 0.02 < holes.sum() / max((views.seen["front"] & (views.panel >= 0)).sum(), 1) < 0.6:
                bank[g].append(holes)
    return {g: np.array(v) for g, v in bank.items() if v}


def prepare(
    atlas: np.ndarray, holes: np.ndarray, panel: np.ndarray, p: int, window: tuple[int, int, int]
) -> np.ndarray:
    """The network input ``(5n + 1, side, side) float32`` of the square ``window`` (y, x,
    side) of panel ``p``, cut from the input of the box around the whole panel and the
    window, as the pipeline builds it: everything outside the panel and the holes filled from
    the panel's nearest known texel, then the candidate fills, their evidence and source
    distances, and the hole mask (``candidates.network_input``)."""
    y, x, side = window
    ys, xs = np.nonzero(panel == p)
    y0, y1 = min(ys.min(), y), max(ys.max() + 1, y + side)
    x0, x1 = min(xs.min(), x), max(xs.max() + 1, x + side)
    inside = panel[y0:y1, x0:x1] == p
    hole = holes[y0:y1, x0:x1] & inside
    known = inside & ~hole
    full = network_input(fill_from_nearest(atlas[y0:y1, x0:x1], known), hole, known)
    return full[:, y - y0 : y - y0 + side, x - x0 : x - x0 + side]


class Crops(torch.utils.data.Dataset):
    """Crops from the atlases of ``split``'s garments, holes from ``bank``; deterministic
    per (seed, epoch, index)."""

    def __init__(self, split: DatasetSplit, bank: dict[GarmentType, np.ndarray], seed: int, epoch_size: int) -> None:
        self.split, self.bank, self.seed, self.epoch_size, self.epoch = split, bank, seed, epoch_size, 0
        self.items = [
            (i, GarmentType(g)) for i, r in enumerate(split.records) for g in r.garments if GarmentType(g) in bank
        ]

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
        return (
            torch.from_numpy(np.stack(inputs)),
            torch.from_numpy(np.stack(targets).transpose(0, 3, 1, 2)),
            torch.from_numpy(np.stack(weights)[:, None]),
        )


def collate(batch):
    return tuple(torch.cat(parts) for parts in zip(*batch, strict=True))


CHUNK = 64  # atlases (of CROPS_PER_ATLAS crops) per cache file
CROP_FORMAT = 1  # bumped whenever network_input changes: cached crops of another format are not reused


def load_bank(path: Path) -> dict[GarmentType, np.ndarray]:
    with np.load(path) as a:
        return {GarmentType(k): np.unpackbits(a[k], axis=-1)[..., :MASK_ATLAS].astype(bool) for k in a.files}


def save_bank(path: Path, bank: dict[GarmentType, np.ndarray]) -> None:
    np.savez_compressed(path, **{g.value: np.packbits(m, axis=-1) for g, m in bank.items()})


def _make_chunk(args: tuple) -> None:
    data, split, bank_path, seed, chunk, path = args
    crops = Crops(DatasetSplit(Path(data), split), load_bank(bank_path), seed, epoch_size=(chunk + 1) * CHUNK)
    inputs, targets, weights = collate([crops[k] for k in range(chunk * CHUNK, (chunk + 1) * CHUNK)])
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, inputs=as_uint8(inputs), targets=as_uint8(targets), weights=weights.bool().numpy())
    tmp.rename(path)


def as_uint8(x: torch.Tensor) -> np.ndarray:
    """Fills, evidence, distances, masks and targets in [0, 1] as uint8 (the fills are uint8 already)."""
    return (x.clamp(0, 1) * 255).round().to(torch.uint8).numpy()


def cache_crops(
    data: Path, split: str, bank_path: Path, seed: int, count: int, work: Path, workers: int
) -> dict[str, torch.Tensor]:
    """``count`` training crops (rounded up to whole chunks) with holes from the bank at
    ``bank_path``, made once by ``workers`` processes into ``work/crops-*.npz`` and loaded as
    uint8 tensors."""
    chunks = [
        (str(data), split, bank_path, seed, c, work / f"crops-v{CROP_FORMAT}-{seed}-{c:04d}.npz")
        for c in range(-(-count // (CHUNK * CROPS_PER_ATLAS)))
    ]
    todo = [c for c in chunks if not c[-1].exists()]
    if todo:
        t0 = time.perf_counter()
        with ProcessPoolExecutor(workers) as pool:
            for done, _ in enumerate(pool.map(_make_chunk, todo), 1):
                print(f"crops: chunk {done}/{len(todo)} ({time.perf_counter() - t0:.0f} s)", flush=True)
    parts: dict[str, list[np.ndarray]] = {"inputs": [], "targets": [], "weights": []}
    for c in chunks:
        with np.load(c[-1]) as a:
            for k in parts:
                parts[k].append(a[k])
    return {k: torch.from_numpy(np.concatenate(v)) for k, v in parts.items()}


def batch_of(cache: dict[str, torch.Tensor], index: np.ndarray, flips: np.ndarray) -> tuple[torch.Tensor, ...]:
    """Float tensors for the cached crops ``index``, each turned by one of the square's eight
    symmetries ``flips`` (0-7): the candidates, evidence and truth turn together."""
    out = []
    for key in ("inputs", "targets", "weights"):
        x = cache[key][torch.from_numpy(index)].float()
        if key != "weights":
            x = x / 255.0
        turned = []
        for b, f in enumerate(flips):
            t = torch.rot90(x[b], int(f) % 4, dims=(1, 2))
            turned.append(t.flip(2) if f >= 4 else t)
        out.append(torch.stack(turned).contiguous(memory_format=torch.channels_last))
    return tuple(out)


def selection_loss(
    weights: torch.Tensor, inputs: torch.Tensor, target: torch.Tensor, hole: torch.Tensor
) -> torch.Tensor:
    """Cross-entropy of the candidate ``weights (b, n, h, w)`` against which candidate is
    nearest the truth at each hole texel, weighted by what choosing matters there (the mean
    squared error of the candidates less the least; texels where they agree do not count)
    and normalised per crop, so that a crop counts the same whatever its colours, as in the
    mean PSNR. Trained through the blend instead (squared error, or its log), the weights
    saturated at the most often right candidate: where the others are better, the softmax's
    vanishing slope then hid them."""
    n = weights.shape[1]
    fills = inputs[:, : 3 * n].unflatten(1, (n, 3))
    errors = ((fills - target.unsqueeze(1)) ** 2).sum(2)  # (b, n, h, w)
    least, label = errors.min(dim=1)
    weight = (errors.mean(dim=1) - least) * hole[:, 0]
    total = weight.sum(dim=(1, 2), keepdim=True)
    nll = -torch.log(weights.gather(1, label.unsqueeze(1)).squeeze(1).clamp(min=1e-6))
    per_crop = (nll * weight / total.clamp(min=1e-12)).sum(dim=(1, 2))
    counted = (total.flatten() > 1e-8).float()
    return (per_crop * counted).sum() / counted.sum().clamp(min=1)


def _image(x: torch.Tensor | np.ndarray) -> np.ndarray:
    """A crop ``(3, h, w)`` in [0, 1] as ``(h, w, 3) uint8``."""
    return (np.asarray(x).transpose(1, 2, 0) * 255).round().astype(np.uint8)


def _crop_hole(inputs: torch.Tensor, weight: torch.Tensor) -> np.ndarray:
    """The hole texels of one crop's panel ``(h, w) bool``, from its input and panel mask."""
    return (inputs[-1].numpy() > 0.5) & (weight[0].numpy() > 0)


@torch.no_grad()
def validate(model: InpaintNet, batches: list) -> dict:
    """Hole PSNR of the network (blending and choosing its likeliest candidate) and of the
    classical Navier-Stokes and offset fills on fixed validation crops (the classical fills
    see the crop only, the network's candidates the whole panel: a training monitor,
    ``eval_texture`` compares them fairly)."""
    model.eval()
    scores: dict[str, list[float]] = {"blend": [], "choice": [], "ns": [], "offset": []}
    for inputs, target, weight in batches:
        weights = model(inputs)
        hard = F.one_hot(weights.argmax(1), weights.shape[1]).permute(0, 3, 1, 2).float()
        outs = {"blend": blend(inputs, weights).numpy(), "choice": blend(inputs, hard).numpy()}
        for b in range(len(inputs)):
            hole = _crop_hole(inputs[b], weight[b])
            crop = _image(inputs[b, :3])  # known texels as in all fills
            panel = np.where(weight[b, 0].numpy() > 0, 0, -1).astype(np.int16)
            for name, out in outs.items():
                scores[name].append(psnr(_image(out[b]), _image(target[b]), hole))
            for method in ("ns", "offset"):
                scores[method].append(psnr(inpaint_classical(crop, hole, panel, method), _image(target[b]), hole))
    model.train()
    return {
        "val_hole_psnr": float(np.nanmean(scores["choice"])),
        **{f"val_hole_psnr_{m}": float(np.nanmean(v)) for m, v in scores.items() if m != "choice"},
    }


def export_onnx(model: InpaintNet, path: Path) -> float:
    """Write the ONNX file (any size, multiples of 8) and return the largest difference from
    torch on a random input."""
    x = torch.rand(1, model.e0.conv.in_channels, 96, 136)
    x[:, -1] = (x[:, -1] > 0.7).float()
    axes = {2: "height", 3: "width"}
    return write_onnx(model, {"input": x}, path, ["weights"], dynamic_axes={"input": axes, "weights": axes})


def quantized_psnr(path: Path, batches: list) -> float:
    """Hole PSNR of the validation crops blended with the weights of the ONNX file at ``path``
    (the int8 model is checked against the float one with it)."""
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    scores = []
    for inputs, target, weight in batches:
        for b in range(len(inputs)):
            x = inputs[b : b + 1]
            weights = torch.from_numpy(session.run(None, {"input": np.ascontiguousarray(x.numpy())})[0])
            scores.append(psnr(_image(blend(x, weights)[0]), _image(target[b]), _crop_hole(inputs[b], weight[b])))
    return float(np.nanmean(scores))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", required=True, help="dataset dir with train and val splits")
    parser.add_argument("--out", default="models/inpaint.onnx")
    parser.add_argument("--work", default="build/inpaint")
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--crops", type=int, default=6144, help="training crops to make once and cycle through")
    parser.add_argument("--round", type=int, default=150, help="steps between validation and checkpoint")
    parser.add_argument("--batch", type=int, default=16, help="crops per step")
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--width", type=int, default=16)
    parser.add_argument("--masks", type=int, default=1500, help="photos to take hole shapes from")
    parser.add_argument("--threads", type=int, default=2, help="training threads, and processes making the crops")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    train_split, val_split = DatasetSplit(Path(args.data), "train"), DatasetSplit(Path(args.data), "val")
    bank_path = work / "holes.npz"
    if not bank_path.exists():
        save_bank(bank_path, hole_bank(train_split, args.masks))
    print({g.value: len(m) for g, m in load_bank(bank_path).items()}, flush=True)
    cache = cache_crops(Path(args.data), "train", bank_path, 0, args.crops, work, args.threads)
    val = Crops(val_split, hole_bank(val_split, 100), seed=1, epoch_size=16)
    val_batches = [collate([val[k] for k in range(j, j + 4)]) for j in range(0, 16, 4)]
    model = InpaintNet(args.width, candidates=2 + COPIES).to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=args.steps, pct_start=0.05)
    step = 0
    ckpt = work / "checkpoint.pt"
    progress = load_checkpoint(ckpt, model, opt, sched)
    if progress is not None:
        step = progress["step"]
        print(f"resumed at step {step}", flush=True)
    log = (work / "log.jsonl").open("a")
    count = len(cache["inputs"])
    while step < args.steps:
        t0, total, n = time.perf_counter(), 0.0, 0
        for _ in range(min(args.round, args.steps - step)):
            rng = np.random.default_rng([0, step])  # the batch of a step does not depend on resuming
            inputs, target, weight = batch_of(
                cache, rng.choice(count, args.batch, replace=False), rng.integers(0, 8, args.batch)
            )
            loss = selection_loss(model(inputs), inputs, target, inputs[:, -1:] * weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            step += 1
            total, n = total + loss.item(), n + 1
        entry = {
            "step": step,
            "loss": total / max(n, 1),
            **validate(model, val_batches),
            "seconds": round(time.perf_counter() - t0, 1),
        }
        log_entry(log, entry)
        save_checkpoint(ckpt, model, opt, sched, step=step)
    float_path = work / "inpaint-float.onnx"
    diff = export_onnx(model, float_path)
    calibration = [{"input": np.ascontiguousarray(x[None].numpy())} for inputs, _, _ in val_batches for x in inputs]
    quantize_onnx(float_path, Path(args.out), calibration)
    print(
        f"exported {args.out} (int8; float in {float_path}, ONNX vs torch max difference {diff:.2e}); "
        f"hole PSNR of the validation crops, float {quantized_psnr(float_path, val_batches):.2f} dB, "
        f"int8 {quantized_psnr(Path(args.out), val_batches):.2f} dB"
    )


if __name__ == "__main__":
    main()
