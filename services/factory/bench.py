"""``make bench``: speed benchmarks; prints a table and writes ``reports/bench.json``.

Dataset generation: samples per second at 384x512 with all annotations written, with one
generator process per core (the way ``make dataset`` runs), start-up included.
"""

import argparse
import json
import tempfile
import time
from argparse import Namespace
from pathlib import Path

from services.factory.dataset import write_dataset

ROOT = Path(__file__).resolve().parents[2]


def bench_dataset(count: int, workers: int, width: int, height: int, mode: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        args = Namespace(out=tmp, count=count, seed=0, split="train", garment="both", mode=mode,
                         width=width, height=height, workers=workers, texture_families="",
                         lighting="", bodies="", progress=False)
        start = time.perf_counter()
        write_dataset(args)
        seconds = time.perf_counter() - start
    return {"samples": count, "workers": workers, "resolution": f"{width}x{height}",
            "seconds": round(seconds, 2), "samples_per_s": round(count / seconds, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--count", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    report = {"dataset": {mode: bench_dataset(args.count, args.workers, 384, 512, mode) for mode in ("model", "product")}}
    print(f"{'benchmark':<24}{'samples':>8}{'workers':>8}{'seconds':>9}{'samples/s':>11}")
    for mode, r in report["dataset"].items():
        print(f"{'dataset ' + mode:<24}{r['samples']:>8}{r['workers']:>8}{r['seconds']:>9}{r['samples_per_s']:>11}")
    out = ROOT / "reports" / "bench.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
