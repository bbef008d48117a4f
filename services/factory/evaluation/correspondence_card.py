"""The dense-correspondence network's model card, from a ``make eval-texture`` report.

Every figure is measured: the report of the run that writes the card, the training log and
``make bench`` when they are there, each named where it is quoted.
"""

import json
from pathlib import Path

VARIANTS = (
    ("landmarks", "landmarks"),
    ("landmarks + outline (TPS, the fallback)", "outline"),
    ("landmarks + outline + dense", "dense"),
)


def transfer_rows(report: dict) -> list[str]:
    """Table rows: split, garment, landmarks' source, transfer, warp error, PSNR, albedo PSNR."""
    rows = []
    for split, r in report.items():
        for g, m in r.items():
            rows.append(
                f"| {split} | {g} | - | exact UV map (the bound) | - | {m['exact_uv_psnr']:.2f} | "
                f"{m['exact_uv_albedo_psnr']:.2f} |"
            )
            for source in ("truth", "predicted"):
                for label, variant in VARIANTS:
                    k = f"{source}_{variant}"
                    if f"{k}_psnr" in m:
                        rows.append(
                            f"| {split} | {g} | {source} | {label} | {m[k + '_warp_error']:.4f} | "
                            f"{m[k + '_psnr']:.2f} | {m[k + '_albedo_psnr']:.2f} |"
                        )
    return rows


def gain_note(report: dict) -> str:
    """Where the dense points win: per landmark source, the types whose warp error they lower and
    the mean over garments with and without them."""
    lines = []
    for split, r in report.items():
        for source in ("truth", "predicted"):
            ok = {g: m for g, m in r.items() if f"{source}_dense_warp_error" in m}
            if not ok:
                continue
            wins = [g for g, m in ok.items() if m[f"{source}_dense_warp_error"] < m[f"{source}_outline_warp_error"]]
            n = sum(m["count"] for m in ok.values())
            mean = {
                v: sum(m[f"{source}_{v}_warp_error"] * m["count"] for m in ok.values()) / n
                for v in ("outline", "dense")
            }
            lines.append(
                f"- {split}, {source} landmarks: the dense points lower the warp error on {len(wins)} of "
                f"{len(ok)} types ({', '.join(wins) or 'none'}); over the {n} garments "
                f"{mean['outline']:.4f} -> {mean['dense']:.4f}.\n"
            )
    return "\n" + "".join(lines) if lines else ""


def training_note(log: Path) -> str:
    """The last epoch's validation figures of the training log ``log`` (JSON lines)."""
    lines = log.read_text().splitlines() if log.exists() else []
    if not lines:  # a training under way has not finished an epoch yet
        return f"\nNo finished epoch in `{log.name}` when this card was written.\n"
    last = json.loads(lines[-1])
    return (
        f"\nValidation after the last epoch (`{log.parent.name}/{log.name}`, epoch {last['epoch'] + 1}): "
        f"mean position error "
        f"{100 * last['val_error_m']:.2f} cm over garment pixels, {100 * last['val_confident_error_m']:.2f} cm over "
        f"the more confident half of each photo's; side right for {last['val_side_accuracy']:.1%} of the pixels.\n"
    )


def timing_note(bench: Path) -> str:
    report = json.loads(bench.read_text()) if bench.exists() else {}
    if "correspondence" not in report:
        return f"\nNo correspondence timing in `{bench.name}` yet: `make bench` measures it.\n"
    r = report["correspondence"]
    return (
        f"\nTime per photo ({r['photo']}, `make bench`, `reports/{bench.name}`): {r['threads_1_ms']} ms on one "
        f"thread, {r['threads_2_ms']} ms on two.\n"
    )


def write_card(model_path: Path, report: dict, card: Path, log: Path, bench: Path) -> None:
    card.write_text(
        f"""# {model_path.name}: dense correspondence

- Network: `services/factory/training/correspondence_net.py`, an encoder to 1/16 with dilated
  context and a decoder to 1/4 (64x48 cells on the 256x192 input), trained from scratch, and
  after a landmark round further from its own file. The shipped landmark network's heatmaps
  join its features at 1/4: it is trained with that network's heatmaps of each augmented photo,
  so a new landmark network needs it retrained or trained further.
- Output: `dense (1, 4, 64, 48)`: per cell the position on the garment draped on the default
  avatar in its A-pose (X, Y in metres, `0.5 * output + (0, 0.9)`: the frame of every
  template's canonical view, shared by all types), the log of a Laplace scale over it (its
  uncertainty) and a logit that the point faces the front. Input: `image (1, 3, 256, 192)`
  RGB in [0, 1], the photo letterboxed as for the landmark network, and `heatmaps (1, 22, 64, 48)`,
  the landmark network's on that input.
- Data: the synthetic photos of `make train-landmarks` (on-model and product shots); targets
  from the generator's UV map through the templates (`services/factory/training/dense_targets.py`),
  on the target garments' visible pixels; the landmark network's augmentation, the mirrored
  photos with X negated.
- Loss: L1 on the position, the Laplace negative log-likelihood (the scale), cross-entropy on
  the side.
- Command: `make train-correspondence` (training, ONNX export, the texture figures and this card);
  `make finetune-correspondence` goes on from the shipped file on a landmark round's photos.
- Use (`services/pipeline/correspondence.py`, `transfer.fit_warp`): the front photo's cells on
  the garment's parse (less its edge band), facing the front, surer than
  `TransferOptions.dense_scale` metres and landing on the canonical silhouette, thinned to at
  most `dense_points`, join the landmarks and outline points as TPS correspondences with their
  own regularization. Without the file, or with `TransferOptions(dense=False)`, the TPS of the
  landmarks and outline runs alone. Back photos keep that TPS.
- Size: {model_path.stat().st_size / 1e6:.2f} MB.

Transfer on the texels the photo shows (`make eval-texture`, this card's run): warp error is the
mean distance between where the warp and where the renderer put each visible texel, over the
photo's diagonal; PSNR against the true atlas, as transferred and with the shading removed.

| split | garment | landmarks | transfer | warp error | PSNR | albedo PSNR |
| --- | --- | --- | --- | --- | --- | --- |
"""
        + "\n".join(transfer_rows(report))
        + "\n"
        + gain_note(report)
        + training_note(log)
        + timing_note(bench)
    )
