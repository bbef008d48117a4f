"""``make eval-texture``: texture-transfer and inpainting accuracy on synthetic photos.

Transfer: the atlas made from a photo against the ground-truth texture, PSNR / SSIM on the
texels that were visible in the photo, and ``warp_error``: the mean distance between where the
warp and where the renderer put each visible texel, over the photo's diagonal. With the
true landmarks and (when the model exists) the predicted ones; TPS on the landmarks alone,
with the outline points, and (when ``models/correspondence.onnx`` exists) with the outline and
the dense correspondence's points.

Inpainting: holes of the real shapes (front-facing texels the photo did not show: arms,
hair, folds) cut into the ground-truth atlas and filled by the network and by every classical
method (``ring`` among them: the network's candidates, the best on the ring of known texels
chosen without the network), each on ``THREADS`` threads; PSNR / SSIM over the front-facing
texels (the paper's whole-panel protocol) and over the hole texels only, with the hole
fraction and the time per atlas.

Albedo: each transfer's PSNR also with the photo's shading removed (``albedo``), and the
atlas through the renderer's own UV map (a perfect correspondence) with and without it.

Back without a back photo: PSNR of the texels only the back panels show against the true
atlas, for the ``mirror``, ``copy`` and ``plain`` strategies (true landmarks, the same hole
fill as the service), over all garments and apart for fabrics with placed prints (the
generator draws the print on the front only: the true back is plain fabric).

Prints a table and writes ``reports/eval-texture.json`` keyed split -> garment -> metric.
Usage: ``python -m services.factory.evaluation.eval_texture --data DIR [--split test] [--size 512]``
"""

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

from api_schemas.garments import GARMENT_CLASS, GarmentType
from services.factory.evaluation.image_metrics import psnr, ssim
from services.factory.synth.dataset import DatasetSplit
from services.pipeline import atlas as codes
from services.pipeline.albedo import remove_shading
from services.pipeline.digitize import AUTO_INPAINT
from services.pipeline.inpaint import CLASSICAL, inpaint_classical
from services.pipeline.inpaint_net import WORK_ATLAS
from services.pipeline.transfer import TransferOptions, transfer
from services.pipeline.views import canonical_views

ROOT = Path(__file__).resolve().parents[3]
MODEL = ROOT / "models" / "landmarks.onnx"
INPAINT_MODEL = ROOT / "models" / "inpaint.onnx"
CORRESPONDENCE_MODEL = ROOT / "models" / "correspondence.onnx"
BENCH = ROOT / "reports" / "bench.json"
THREADS = 2  # the inpainted panels' threads, every method alike


def seen_texels(split: DatasetSplit, sample: dict, garment: GarmentType, size: int) -> np.ndarray:
    """Texels visible in the photo ``(s, s) bool``, small gaps between photo pixels closed."""
    seen = split.visibility(sample, garment, size).astype(np.uint8)
    return cv2.morphologyEx(seen, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)).astype(bool)


def texel_of_pixels(sample: dict, garment: GarmentType, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The photo's pixels of the garment ``(h, w) bool`` and the flat atlas texel index each
    shows through the renderer's UV map ``(k,) int``."""
    hit = sample["uv_garment"] == GARMENT_CLASS[garment]
    uv = sample["uv"][hit]
    texel = np.clip((uv[:, 1] * size).astype(int), 0, size - 1) * size + np.clip(
        (uv[:, 0] * size).astype(int), 0, size - 1
    )
    return hit, texel


def true_photo_positions(sample: dict, garment: GarmentType, size: int) -> np.ndarray:
    """Mean photo position (pixel centres) of every texel the photo shows ``(s, s, 2)``, NaN elsewhere."""
    hit, flat = texel_of_pixels(sample, garment, size)
    ys, xs = np.nonzero(hit)
    count = np.bincount(flat, minlength=size * size)
    out = np.full((size * size, 2), np.nan)
    ok = count > 0
    out[ok, 0] = np.bincount(flat, xs + 0.5, size * size)[ok] / count[ok]
    out[ok, 1] = np.bincount(flat, ys + 0.5, size * size)[ok] / count[ok]
    return out.reshape(size, size, 2)


def exact_atlas(sample: dict, garment: GarmentType, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The atlas the photo gives through the renderer's own UV map ``(s, s, 3) uint8`` (each
    texel the mean of the pixels that show it) and where it has a pixel ``(s, s) bool``: the
    transfer with a perfect correspondence, the bound for the warp."""
    hit, flat = texel_of_pixels(sample, garment, size)
    count = np.bincount(flat, minlength=size * size)
    colour = np.stack([np.bincount(flat, sample["image"][hit][:, c], size * size) for c in range(3)], axis=-1)
    got = count > 0
    out = np.zeros((size * size, 3), np.uint8)
    out[got] = np.round(colour[got] / count[got, None]).astype(np.uint8)
    return out.reshape(size, size, 3), got.reshape(size, size)


def exact_metrics(views, sample, garment, truth, seen) -> dict:
    """PSNR of the exact-UV atlas on the seen texels, as it is and with its shading removed."""
    atlas, got = exact_atlas(sample, garment, views.atlas_size)
    scored = got & seen & (views.panel >= 0)
    return {
        "exact_uv_psnr": psnr(atlas, truth, scored),
        "exact_uv_albedo_psnr": psnr(remove_shading(atlas, got & (views.panel >= 0), views.panel), truth, scored),
    }


def service_fill(views, atlas: np.ndarray, holes: np.ndarray, network=None) -> np.ndarray:
    """``atlas (s, s, 3) uint8`` with ``holes (s, s) bool`` filled as the service's ``auto``
    fills them (``AUTO_INPAINT``: the network where it is chosen and given, else ``ring``)."""
    if network is not None and AUTO_INPAINT[views.garment.category] == "network":
        return network.inpaint(atlas, holes, views.panel)
    return inpaint_classical(atlas, holes, views.panel, "ring", threads=THREADS)


def transfer_metrics(
    views, sample, landmarks, truth, seen, positions, outline: bool, dense=None, network=None, min_facing: float = 0.0
) -> dict:
    """The transfer's figures, ``filled_psnr`` among them: the atlas after the service's hole
    fill (:func:`service_fill`) against the truth over every front-facing texel (what a buyer
    sees of the front, the fill of what the transfer left out included)."""
    result = transfer(
        views,
        sample["image"],
        landmarks,
        sample["segmentation"],
        options=TransferOptions(outline=outline, back="inpaint", albedo=False, min_facing=min_facing),
        dense=dense,
    )
    scored = (result.source == codes.SEEN) & seen
    albedo = remove_shading(result.atlas, result.source == codes.SEEN, views.panel)
    xy = result.front.at(views.texel_xy)
    both = views.seen["front"] & ~np.isnan(positions[..., 0]) & ~np.isnan(xy[..., 0])
    diag = float(np.hypot(*sample["image"].shape[:2]))
    return {
        "psnr": psnr(result.atlas, truth, scored),
        "albedo_psnr": psnr(albedo, truth, scored),
        "ssim": ssim(result.atlas, truth, scored),
        "warp_error": float(np.linalg.norm(xy[both] - positions[both], axis=1).mean() / diag),
        "seen_fraction": float(scored.sum() / max(seen.sum(), 1)),
        "dense_points": float(result.front.dense_points),
        "filled_psnr": psnr(
            service_fill(views, result.atlas, result.source == codes.HOLE, network),
            truth,
            views.seen["front"] & (views.panel >= 0),
        ),
    }


BACKS = ("mirror", "copy", "plain")  # the back strategies without a back photo, compared
PRINTED = ("chest_print", "text")  # texture families with placed prints (a tiled word is one too)


def back_metrics(views, sample, landmarks, truth, network=None) -> dict:
    """PSNR of the back panels (the texels only the back shows) against the true atlas, for
    each back strategy, after the same hole fill as the service's ``auto`` (``AUTO_INPAINT``:
    the network where it is chosen and given, else ``ring``)."""
    back = views.seen["back"] & ~views.seen["front"] & (views.panel >= 0)
    out = {}
    for strategy in BACKS:
        result = transfer(
            views, sample["image"], landmarks, sample["segmentation"], options=TransferOptions(back=strategy)
        )
        filled = service_fill(views, result.atlas, result.source == codes.HOLE, network)
        out[f"back_{strategy}_psnr"] = psnr(filled, truth, back)
    return out


def inpaint_metrics(views, truth, seen, method: str, network=None) -> dict:
    front = views.seen["front"] & (views.panel >= 0)
    holes = front & ~seen
    damaged = truth.copy()
    damaged[holes] = 0
    t, cpu = time.perf_counter(), time.process_time()
    if method == "network":
        filled = network.inpaint(damaged, holes, views.panel)
    else:
        filled = inpaint_classical(damaged, holes, views.panel, method, threads=THREADS)
    ms, cpu_ms = (time.perf_counter() - t) * 1e3, (time.process_time() - cpu) * 1e3
    return {
        "psnr_panel": psnr(filled, truth, front),
        "ssim_panel": ssim(filled, truth, front),
        "psnr_hole": psnr(filled, truth, holes),
        "ssim_hole": ssim(filled, truth, holes),
        "hole_fraction": float(holes.sum() / max(front.sum(), 1)),
        "ms": ms,
        "cpu_ms": cpu_ms,  # all threads; rises less than the wall time with the machine's load
    }


def evaluate(
    split: DatasetSplit,
    size: int,
    count: int,
    model=None,
    network=None,
    correspondence=None,
    fills: bool = True,
    min_facing: float = 0.0,
) -> dict:
    """The report of one split; ``fills`` False: the transfers alone (no back or inpainting
    rows); ``min_facing``: the transfers' ``TransferOptions.min_facing``."""
    rows: dict[GarmentType, dict[str, list[float]]] = {}
    for i in range(min(count, len(split))):
        sample = split[i]
        predicted = model.predict(sample["image"], "auto") if model is not None else None
        field = None
        if correspondence is not None and predicted is not None and predicted.heatmaps is not None:
            field = correspondence.predict(sample["image"], predicted.heatmaps, predicted.window)
        # The TPS on the landmarks, with the outline, and with the outline and the dense points.
        variants = [("landmarks", False, None), ("outline", True, None)] + (
            [("dense", True, field)] if field is not None else []
        )
        for g, pts in sample["landmarks"].items():
            g = GarmentType(g)
            views = canonical_views(g, size)
            truth = split.atlas(i, g, size)
            seen = seen_texels(split, sample, g, size) & views.seen["front"]
            if seen.sum() < 100:
                continue
            positions = true_photo_positions(sample, g, size)
            marks = {"truth": np.column_stack([pts, np.ones(len(pts))])}
            if predicted is not None:
                marks["predicted"] = (
                    predicted.landmarks[g]
                    if g in predicted.landmarks
                    else model.predict(sample["image"], g).landmarks[g]
                )
            row = rows.setdefault(g, {})
            for source, lm in marks.items():
                for variant, outline, dense in variants:
                    key = f"{source}_{variant}"
                    try:
                        m = transfer_metrics(
                            views, sample, lm, truth, seen, positions, outline, dense, network, min_facing
                        )
                    except ValueError:  # too few usable predicted landmarks: counted, not scored
                        row.setdefault(f"{key}_failed", []).append(1.0)
                        continue
                    for name, value in m.items():
                        row.setdefault(f"{key}_{name}", []).append(value)
            for name, value in exact_metrics(views, sample, g, truth, seen).items():
                row.setdefault(name, []).append(value)
            if not fills:
                continue
            try:
                backs = back_metrics(views, sample, marks["truth"], truth, network)
            except ValueError:
                backs = {}
            printed = sample["record"].garments[g].texture.family in PRINTED
            for name, value in backs.items():
                row.setdefault(name, []).append(value)
                row.setdefault(name.replace("back_", "printed_back_" if printed else "plain_fabric_back_"), []).append(
                    value
                )
            for method in ("network", *CLASSICAL) if network is not None else CLASSICAL:
                for name, value in inpaint_metrics(views, truth, seen, method, network).items():
                    row.setdefault(f"inpaint_{method}_{name}", []).append(value)
    report = {}
    for g, row in rows.items():
        report[g.value] = {
            k: float(np.nansum(v)) if k.endswith("_failed") else float(np.nanmean(v)) for k, v in row.items()
        }
        report[g.value]["count"] = len(row.get("truth_landmarks_psnr", []))
    return report


def print_table(report: dict) -> None:
    for split, r in report.items():
        for g, m in r.items():
            print(f"\n{split} / {g} ({m['count']} garments)")
            print(f"  {'transfer':<28}{'PSNR':>7}{'albedo':>7}{'SSIM':>7}{'warp err':>10}{'seen':>7}{'filled':>8}")
            if "exact_uv_psnr" in m:
                print(f"  {'exact UV map':<28}{m['exact_uv_psnr']:>7.2f}{m['exact_uv_albedo_psnr']:>7.2f}")
            for key in (f"{s}_{v}" for s in ("truth", "predicted") for v in ("landmarks", "outline", "dense")):
                if f"{key}_psnr" in m:
                    print(
                        f"  {key:<28}{m[key + '_psnr']:>7.2f}{m[key + '_albedo_psnr']:>7.2f}{m[key + '_ssim']:>7.3f}"
                        f"{m[key + '_warp_error']:>10.4f}{m[key + '_seen_fraction']:>7.2f}"
                        + (f"{m[key + '_filled_psnr']:>8.2f}" if key + "_filled_psnr" in m else "")
                    )
            print(f"  {'back (no back photo) PSNR':<28}" + "".join(f"{b:>8}" for b in BACKS))
            for group, label in (("back", "all"), ("printed_back", "printed"), ("plain_fabric_back", "no print")):
                if f"{group}_plain_psnr" in m:
                    print(f"  {label:<28}" + "".join(f"{m[f'{group}_{b}_psnr']:>8.2f}" for b in BACKS))
            print(
                f"  {'inpainting':<28}{'PSNR':>7}{'SSIM':>7}{'hole PSNR':>10}{'hole SSIM':>10}{'holes':>7}{'ms':>7}"
                f"{'cpu ms':>8}"
            )
            for method in ("network", *CLASSICAL):
                p = f"inpaint_{method}_"
                if p + "psnr_panel" not in m:
                    continue
                print(
                    f"  {method:<28}{m[p + 'psnr_panel']:>7.2f}{m[p + 'ssim_panel']:>7.3f}{m[p + 'psnr_hole']:>10.2f}"
                    f"{m[p + 'ssim_hole']:>10.3f}{m[p + 'hole_fraction']:>7.3f}{m[p + 'ms']:>7.0f}"
                    f"{m[p + 'cpu_ms']:>8.0f}"
                )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", action="append", default=None)
    parser.add_argument("--size", type=int, default=512, help="atlas size")
    parser.add_argument("--count", type=int, default=100, help="photos per split")
    parser.add_argument("--model", default=str(MODEL), help="landmark model; skipped when missing")
    parser.add_argument("--inpaint-model", default=str(INPAINT_MODEL), help="skipped when missing")
    parser.add_argument("--correspondence-model", default=str(CORRESPONDENCE_MODEL), help="skipped when missing")
    parser.add_argument("--correspondence-card", default="", help="also write the correspondence network's card here")
    parser.add_argument(
        "--correspondence-log",
        default=str(ROOT / "build" / "correspondence" / "log.jsonl"),
        help="the correspondence network's training log, for its card",
    )
    parser.add_argument("--transfer-only", action="store_true", help="the transfers alone: no back or inpainting rows")
    parser.add_argument(
        "--min-facing", type=float, default=TransferOptions.min_facing, help="the transfers' TransferOptions.min_facing"
    )
    parser.add_argument("--card", default="", help="also write the inpainting network's model card here")
    parser.add_argument(
        "--log", default=str(ROOT / "build" / "inpaint" / "log.jsonl"), help="training log, for the card"
    )
    args = parser.parse_args()
    model = network = correspondence = None
    if Path(args.correspondence_model).exists():
        from services.pipeline.correspondence import CorrespondenceModel

        correspondence = CorrespondenceModel(args.correspondence_model, threads=2)
    if Path(args.model).exists():
        from services.pipeline.landmarks import LandmarkModel

        model = LandmarkModel(args.model, threads=2)
    if Path(args.inpaint_model).exists():
        from services.pipeline.inpaint_net import InpaintModel

        network = InpaintModel(args.inpaint_model, threads=THREADS)
    report = {
        s: evaluate(
            DatasetSplit(Path(args.data), s),
            args.size,
            args.count,
            model,
            network,
            correspondence,
            not args.transfer_only,
            args.min_facing,
        )
        for s in args.split or ["test"]
    }
    print_table(report)
    out = ROOT / "reports" / "eval-texture.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n")
    if args.correspondence_card:
        from services.factory.evaluation.correspondence_card import write_card as write_correspondence_card

        if correspondence is None:
            raise SystemExit(f"no correspondence network at {args.correspondence_model}: no card to write")
        card, log = Path(args.correspondence_card), Path(args.correspondence_log)
        write_correspondence_card(Path(args.correspondence_model), report, card, log, BENCH)
    if args.card:
        if network is None:
            raise SystemExit(f"no inpainting network at {args.inpaint_model}: no card to write")
        write_card(Path(args.inpaint_model), report, Path(args.card), Path(args.log), args.size, BENCH)


def write_card(model_path: Path, report: dict, card: Path, log: Path, size: int, bench: Path) -> None:
    """The model card next to ``inpaint.onnx``: data, command, input, output, metrics, size.
    Every figure is measured: this run's ``report``, ``bench`` (``make bench``) when it is there
    and the training ``log`` when it is there, each named where it is quoted."""
    card.write_text(
        f"""# {model_path.name}: atlas inpainting

- Network: `services/factory/training/inpaint_net.py`, a U-Net of gated convolutions (encoder to 1/8, dilated
  context, light decoder), trained from scratch. It is given complete fills of the holes,
  the classical `offset` fill, Navier-Stokes and the copies along the offsets under which the
  panel's texture repeats best (`candidates.fill_candidates`), each with the evidence of how it
  does near every texel and how far its colours come from, and
  predicts per texel a softmax over them (`weights`); known texels are put back exactly.
  Exported as float ONNX, then quantized to int8 (`services/factory/training/quantize.py`: weights per
  channel, activations calibrated on the validation crops, the softmax kept float); `make train-inpaint`
  prints the validation hole PSNR of both.
- Data: the atlases of the synthetic photos of `make train-landmarks` (their textures regenerated
  at 512x512) with real hole shapes: the front-facing texels that other photos of the same garment
  did not show (arms, hair, folds), from the generator's visibility maps; 128x128 crops inside
  one panel, prepared as the pipeline prepares a panel.
- Command: `make train-inpaint` (training, ONNX export, evaluation and this card); figures from
  `make eval-texture` (holes of the test photos, never seen in training).
- Input: `input (1, 5n + 1, h, w)` float for `n` candidates, `h` and `w` multiples of 8: their RGB
  in [0, 1], then their evidence (root mean squared error nearby, in [0, 1]), then how far their
  colours come from (texels / 64, at most 1), then the hole mask (1 = hole)
  (`services.pipeline.candidates.network_input`). Output: `weights (1, n, h, w)`, a
  softmax over the candidates; the pipeline scales each candidate's weights by how it does on a
  ring of known texels around the panel's holes (`candidates.ring_scores`), counts the `offset`
  fill (candidate 0) `PRIOR` times, sharpens the weights (`inpaint_net.calibrate`) and blends
  the candidates with them. The classical `ring` fill takes, per panel, the one candidate with
  the best ring score instead (`candidates.ring_fill`): the same candidates without the network.
  It runs per panel at atlas {WORK_ATLAS} (`services/pipeline/inpaint_net.py`; a larger atlas shrunk
  by its side over {WORK_ATLAS}, the weights upsampled and applied to the full-resolution fills;
  `ring` scores its candidates there too).
- Size: {model_path.stat().st_size / 1e6:.2f} MB.
- Use: `--inpaint network`; `auto` runs what `AUTO_INPAINT` in `services/pipeline/digitize.py` names per
  category (now `ring` on both: the network has to earn its time over `ring` in the table below).
  `ring`, `offset` and the other classical fills by name.

Hole-only and whole-panel PSNR/SSIM against the true texture, atlas {size}, with the hole fraction
of the front panels and the time per atlas (`make eval-texture`, this card's run; every method's
panels on {THREADS} threads; `ms` is wall time, which rises with the load of the machine, `cpu ms` the
CPU time of all the threads, which rises much less):

| split | garment | method | hole PSNR | hole SSIM | panel PSNR | panel SSIM | holes | ms | cpu ms |
| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |
"""
        + "\n".join(_metric_rows(report))
        + "\n\n"
        + _gain_note(report)
        + _timing_note(bench)
        + _training_note(log)
    )


def _metric_rows(report: dict) -> list[str]:
    """The card's table rows, one per split, garment and inpainting method."""
    rows = []
    for split, r in report.items():
        for g, m in r.items():
            for method in ("network", *CLASSICAL):
                p = f"inpaint_{method}_"
                if p + "psnr_hole" in m:
                    rows.append(
                        f"| {split} | {g} | {method} | {m[p + 'psnr_hole']:.2f} | {m[p + 'ssim_hole']:.3f} | "
                        f"{m[p + 'psnr_panel']:.2f} | {m[p + 'ssim_panel']:.3f} | {m[p + 'hole_fraction']:.3f} | "
                        f"{m[p + 'ms']:.0f} | {m[p + 'cpu_ms']:.0f} |"
                    )
    return rows


def _gain_note(report: dict) -> str:
    """What the network adds over ``ring`` and ``offset`` in this run: hole PSNR, and CPU time."""
    lines = []
    for split, r in report.items():
        for g, m in r.items():
            if "inpaint_network_psnr_hole" not in m:
                continue
            cells = [
                f"{m['inpaint_network_psnr_hole'] - m[f'inpaint_{b}_psnr_hole']:+.2f} dB hole PSNR over `{b}` "
                f"for {m['inpaint_network_cpu_ms'] / m[f'inpaint_{b}_cpu_ms']:.1f} times its CPU time"
                for b in ("ring", "offset")
                if f"inpaint_{b}_psnr_hole" in m
            ]
            lines.append(f"- {split} / {g}: " + "; ".join(cells) + ".\n")
    return "The network against the fills without it, in this run:\n\n" + "".join(lines) if lines else ""


def _timing_note(bench: Path) -> str:
    """The 1024² times of ``make bench`` (``inpaint`` and ``end_to_end``), when ``bench`` has them."""
    report = json.loads(bench.read_text()) if bench.exists() else {}
    if "inpaint" not in report:
        return (
            f"\nNo `{_shown(bench)}` when this card was written: `make bench` measures the 1024² times, and the "
            f"card quotes them when it is there.\n"
        )
    r = report["inpaint"]
    written = time.strftime("%Y-%m-%d %H:%M", time.localtime(bench.stat().st_mtime))
    threads = r.get("threads", "?")
    times = ", ".join(f"{_bench_label(k, threads)} {v:.0f} ms" for k, v in r.items() if k.endswith("_ms"))
    note = (
        f"\nTimes from `{_shown(bench)}` (`make bench`, written {written}{_taken(r)}): the holes of a 1024² "
        f"T-shirt atlas ({r['hole_fraction']:.1%} of its panels): {times}.\n"
    )
    end = report.get("end_to_end", {})
    runs = [(k, g, e) for k, v in end.items() if isinstance(v, dict) for g, e in v.items() if "last_stages_ms" in e]
    if runs:
        cells = "; ".join(
            f"{g} `--inpaint {k}` ({_fills(e['inpainting'])}) {e['total_ms']:.0f} ms, the inpainting "
            f"{e['last_stages_ms']['inpaint'] / e['last_stages_ms']['total']:.0%} of the last run"
            for k, g, e in runs
        )
        note += (
            f"End to end from the decoded {end['photo']} photo to the GLBs (model threads {end.get('threads', '?')}, "
            f"the classical fills on one{_taken(end)}): {cells}.\n"
        )
    return note


def _fills(inpainting: object) -> str:
    """The fill that ran, from a ``bench.json`` run: one name, or a garment -> name mapping."""
    return ", ".join(sorted(set(inpainting.values()))) if isinstance(inpainting, dict) else str(inpainting)


def _taken(r: dict) -> str:
    """How a ``bench.json`` section was measured, when it says: best of how many, cores, load."""
    if "repeat" not in r:
        return ""
    return f", best of {r['repeat']}, {r['cpus']} cores, 1-minute load average {r['load_1m']} at its end"


def _bench_label(key: str, threads: object) -> str:
    """A time's name in ``bench.json`` as the card says it: ``network_ms`` (its panels on the
    bench's ``threads``), ``offset_ms`` (one thread), ``ring_threads_2_ms`` (2 threads)."""
    name, _, on = key.removesuffix("_ms").partition("_threads_")
    count = on or str(threads if name == "network" else 1)
    return f"`{name}` on {count} thread{'' if count == '1' else 's'}"


def _training_note(log: Path) -> str:
    """The validation curve and the training time from the training ``log``, when it is there."""
    if not log.exists():
        return f"\nNo training log at `{_shown(log)}` when this card was written.\n"
    entries = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    curve = ", ".join(f"{e['step']}: {e['val_hole_psnr']:.2f}" for e in entries)
    minutes = sum(e["seconds"] for e in entries) / 60
    return (
        f"\nTraining log (`{_shown(log)}`), hole PSNR of the validation crops by step (each texel its likeliest "
        f"candidate): {curve} (Navier-Stokes on the same crops: {entries[-1]['val_hole_psnr_ns']:.2f}, offset "
        f"{entries[-1]['val_hole_psnr_offset']:.2f}, each on the crop alone); {minutes:.0f} minutes of training "
        f"on this machine.\n"
    )


def _shown(path: Path) -> Path:
    """``path`` relative to the repository when it is inside it."""
    return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path


if __name__ == "__main__":
    main()
