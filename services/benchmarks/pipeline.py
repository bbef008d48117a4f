"""``make bench``: speed benchmarks; prints a table and writes ``reports/bench.json``.

- ``dataset``: synthetic samples per second at 384x512 with all annotations written, one
  generator process per core (the way ``make dataset`` runs), start-up included.
- ``tps``: the texture warp of one photo into all panels of a 1024x1024 atlas (TPS fit on 14
  landmarks, exact on a coarse grid, interpolated, ``cv2.remap``), against
  ``cv2.ThinPlateSplineShapeTransformer.warpImage`` producing a 1024x1024 image from the same
  14 points.
- ``landmarks``: the ONNX landmark network per photo (pre- and post-processing included).
- ``landmarks_square``: the same on that photo widened to a square (two views, ``WIDE_VIEW``).
- ``correspondence``: the ONNX dense-correspondence network per photo, when it is shipped.
- ``inpaint``: the holes of that photo's T-shirt atlas (1024x1024) filled by the network (its
  panels on ``THREADS`` threads) and by each classical method (on one thread, as ``digitize``
  runs them; ``ring``, the network's candidates without the network, on ``THREADS`` too)
  (bleeding excluded).
- ``end_to_end``: decoded 1024x1365 photo -> landmarks (and dense correspondence) -> transfer ->
  inpaint -> GLBs, model
  loading excluded, with the default inpainting (``auto``) and with ``ring``.

Usage: ``python -m services.benchmarks.pipeline [--only tps,landmarks,correspondence,inpaint,end_to_end,dataset]``
"""

import argparse
import json
import os
import tempfile
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from api_schemas.garments import GarmentType
from services.factory.synth.dataset import DatasetSplit, dataset_options, write_dataset
from services.pipeline.transfer import TransferOptions, fit_warp
from services.pipeline.views import canonical_views

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "landmarks.onnx"
CORRESPONDENCE_MODEL = ROOT / "models" / "correspondence.onnx"
THREADS = 2  # the digitizer's model threads (the network's panels run on them)
END_TO_END_INPAINTING = ("auto", "ring")


def best_ms(fn, repeat: int) -> float:
    """Best-of-``repeat`` wall time in milliseconds after one untimed call (first-call
    allocations and thread pools are part of loading; the machine's noise is one-sided)."""
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return round(min(times) * 1e3, 2)


def machine(repeat: int) -> dict:
    """How the times of a benchmark were taken: best of ``repeat``, on how many cores, under what
    load (the 1-minute load average when it ended: other jobs on the machine slow every time)."""
    return {"repeat": repeat, "cpus": os.cpu_count(), "load_1m": round(os.getloadavg()[0], 1)}


def bench_dataset(count: int, workers: int, width: int, height: int, mode: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        args = dataset_options(
            tmp, count=count, seed=0, split="train", mode=mode, width=width, height=height, workers=workers
        )
        start = time.perf_counter()
        write_dataset(args)
        seconds = time.perf_counter() - start
    return {
        "samples": count,
        "workers": workers,
        "resolution": f"{width}x{height}",
        "seconds": round(seconds, 2),
        "samples_per_s": round(count / seconds, 2),
    }


def photo_sample(tmp: str, width: int = 1024, height: int = 1365) -> dict:
    """A synthetic on-model photo that shows both garments."""
    write_dataset(dataset_options(tmp, count=4, seed=1, split="test", width=width, height=height, workers=1))
    split = DatasetSplit(Path(tmp), "test")
    return next(split[i] for i in range(len(split)) if len(split[i]["landmarks"]) == 2)


def square_photo(photo: np.ndarray) -> np.ndarray:
    """``photo (h, w, 3)`` widened to ``(h, h, 3)`` with its edge columns, as square catalog photos are."""
    side = photo.shape[0] - photo.shape[1]
    return cv2.copyMakeBorder(photo, 0, 0, side // 2, side - side // 2, cv2.BORDER_REPLICATE)


def bench_tps(sample: dict, repeat: int = 10) -> dict:
    garment = GarmentType.tshirt
    views = canonical_views(garment, 1024)
    pts = sample["landmarks"][garment.value]
    landmarks = np.column_stack([pts, np.ones(len(pts))])
    photo, seg = sample["image"], sample["segmentation"]
    options = TransferOptions(outline=False)

    def ours():
        xy = fit_warp(views, landmarks, seg, options).remap(views.texel_remap)
        cv2.remap(photo, xy, None, cv2.INTER_LINEAR)

    canonical = views.landmarks.astype(np.float32)
    target = pts[:, :2].astype(np.float32)
    # warpImage maps output pixels back to the input: the same backward warp, on a 1024^2
    # output whose control points span it as the atlas' panels do.
    scale = 1024 / max(views.shape)
    transformer = cv2.createThinPlateSplineShapeTransformer(0)
    matches = [cv2.DMatch(i, i, 0) for i in range(len(target))]
    transformer.estimateTransformation(target[None], (canonical * scale)[None], matches)

    def theirs():
        transformer.warpImage(cv2.resize(photo, (1024, 1024)))

    ours_ms, theirs_ms = best_ms(ours, repeat), best_ms(theirs, max(3, repeat // 3))
    return {
        "atlas": 1024,
        "landmarks": len(pts),
        "ours_ms": ours_ms,
        "opencv_warpimage_ms": theirs_ms,
        "speedup": round(theirs_ms / ours_ms, 1),
    }


def bench_network(load: Callable[[int], Any], inputs: tuple, photo: np.ndarray, repeat: int = 20) -> dict:
    """A network's ``predict(*inputs)`` per photo on 1 and 2 threads; ``load(threads)`` gives the model."""
    out = {}
    for threads in (1, 2):
        model = load(threads)
        model.predict(*inputs)
        out[f"threads_{threads}_ms"] = best_ms(partial(model.predict, *inputs), repeat)
    out["photo"] = "x".join(map(str, photo.shape[1::-1]))
    return out


def bench_inpaint(sample: dict, repeat: int = 3) -> dict:
    from services.pipeline import atlas as codes
    from services.pipeline.digitize import Digitizer
    from services.pipeline.inpaint import CLASSICAL, inpaint_classical
    from services.pipeline.transfer import transfer

    digitizer = Digitizer(MODEL, threads=THREADS)
    g = GarmentType.tshirt
    prediction, _ = digitizer.predict(sample["image"], g)
    views = canonical_views(g, 1024)
    moved = transfer(views, sample["image"], prediction.landmarks[g], prediction.segmentation)
    holes = moved.source == codes.HOLE
    out = {
        "atlas": 1024,
        "threads": THREADS,
        "hole_fraction": round(float(holes.sum() / max((views.panel >= 0).sum(), 1)), 3),
    }
    if digitizer.inpainter is not None:
        out["network_ms"] = best_ms(partial(digitizer.inpainter.inpaint, moved.atlas, holes, views.panel), repeat)
    for method in CLASSICAL:
        out[f"{method}_ms"] = best_ms(partial(inpaint_classical, moved.atlas, holes, views.panel, method), repeat)
    ring = partial(inpaint_classical, moved.atlas, holes, views.panel, "ring", threads=THREADS)
    out[f"ring_threads_{THREADS}_ms"] = best_ms(ring, repeat)
    return out | machine(repeat)


def bench_end_to_end(sample: dict, repeat: int = 3) -> dict:
    """Per inpainting option of ``END_TO_END_INPAINTING`` and garment of the photo: the best total time,
    the stage timings of the last run and the fill that ran (``auto`` resolved)."""
    from services.pipeline.digitize import DigitizeOptions, Digitizer
    from services.pipeline.imageio import decode_image
    from services.settings import Settings

    settings = Settings()
    limits = {"max_pixels": settings.max_pixels, "min_side": settings.min_side}
    ok, jpeg = cv2.imencode(".jpg", sample["image"][..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 92])
    data = jpeg.tobytes()
    digitizer = Digitizer(MODEL, threads=THREADS)

    def run(garment: GarmentType, options: DigitizeOptions, last: dict) -> None:
        """Decode and digitize once; this run's stage timings and fill replace those in ``last``."""
        t = time.perf_counter()
        image = decode_image(data, **limits)
        decode = (time.perf_counter() - t) * 1e3
        result = digitizer.digitize(image, garment, options=options)
        last.clear()
        last.update(
            last_stages_ms=dict(result.timings_ms, decode=round(decode, 1)),
            inpainting=result.result_json()["inpainting"],
        )

    out: dict = {"photo": "x".join(map(str, sample["image"].shape[1::-1])), "threads": THREADS}
    for garment in map(GarmentType, sample["landmarks"]):  # the garments the photo shows
        digitizer.digitize(decode_image(data, **limits), garment)  # warm: canonical views, caches
        for inpaint in END_TO_END_INPAINTING:
            last: dict = {}
            total_ms = best_ms(partial(run, garment, DigitizeOptions(inpaint=inpaint), last), repeat)
            out.setdefault(inpaint, {})[garment.value] = {"total_ms": total_ms, **last}
    return out | machine(repeat)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--count", type=int, default=200, help="samples per dataset benchmark")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--only", default="tps,landmarks,correspondence,inpaint,end_to_end,dataset")
    args = parser.parse_args()
    only = set(args.only.split(","))
    report: dict = {}
    from services.pipeline.landmarks import LandmarkModel

    with tempfile.TemporaryDirectory() as tmp:
        sample = photo_sample(tmp) if only & {"tps", "landmarks", "correspondence", "inpaint", "end_to_end"} else None
        if "tps" in only:
            report["tps"] = bench_tps(sample)
        if "landmarks" in only and MODEL.exists():
            report["landmarks"] = bench_network(partial(LandmarkModel, MODEL), (sample["image"],), sample["image"])
            square = square_photo(sample["image"])  # the wide view: the whole photo and its centre window
            report["landmarks_square"] = bench_network(partial(LandmarkModel, MODEL), (square,), square)
        if "correspondence" in only and CORRESPONDENCE_MODEL.exists() and MODEL.exists():
            from services.pipeline.correspondence import CorrespondenceModel

            heatmaps = LandmarkModel(MODEL).predict(sample["image"]).heatmaps
            report["correspondence"] = bench_network(
                partial(CorrespondenceModel, CORRESPONDENCE_MODEL), (sample["image"], heatmaps), sample["image"]
            )
        if "inpaint" in only and MODEL.exists():
            report["inpaint"] = bench_inpaint(sample)
        if "end_to_end" in only and MODEL.exists():
            report["end_to_end"] = bench_end_to_end(sample)
    if "dataset" in only:
        report["dataset"] = {
            mode: bench_dataset(args.count, args.workers, 384, 512, mode) for mode in ("model", "product")
        }
    print_table(report)
    out = ROOT / "reports" / "bench.json"
    out.parent.mkdir(exist_ok=True)
    previous = json.loads(out.read_text()) if out.exists() else {}
    out.write_text(json.dumps(previous | report, indent=1) + "\n")


def print_table(report: dict) -> None:
    if "tps" in report:
        r = report["tps"]
        print(
            f"tps warp, 1024^2 atlas, {r['landmarks']} points: ours {r['ours_ms']} ms, "
            f"cv2 warpImage {r['opencv_warpimage_ms']} ms, {r['speedup']}x"
        )
    for name, label in (
        ("landmarks", "landmark network"),
        ("landmarks_square", "landmark network, square photo"),
        ("correspondence", "dense correspondence"),
    ):
        if name in report:
            r = report[name]
            print(f"{label} on {r['photo']}: {r['threads_1_ms']} ms (1 thread), {r['threads_2_ms']} ms (2 threads)")
    if "inpaint" in report:
        r = report["inpaint"]
        times = ", ".join(f"{k[:-3]} {v} ms" for k, v in r.items() if k.endswith("_ms"))
        print(f"inpainting, {r['atlas']}^2 T-shirt atlas, {r['hole_fraction']:.1%} of the panels holes: {times}")
    if "end_to_end" in report:
        r = report["end_to_end"]
        for inpaint in END_TO_END_INPAINTING:
            for g, e in r.get(inpaint, {}).items():
                print(
                    f"end to end {g} ({r['photo']}), --inpaint {inpaint} ({e['inpainting']}): {e['total_ms']} ms "
                    f"{e['last_stages_ms']}"
                )
    if "dataset" in report:
        print(f"{'dataset':<24}{'samples':>8}{'workers':>8}{'seconds':>9}{'samples/s':>11}")
        for mode, r in report["dataset"].items():
            print(f"{mode:<24}{r['samples']:>8}{r['workers']:>8}{r['seconds']:>9}{r['samples_per_s']:>11}")


if __name__ == "__main__":
    main()
