"""Synthetic datasets on disk: writer (``make dataset``) and loader.

Layout (see ``../shared/DESIGN.md``)::

    DIR/dataset.json                 generator version, config, classes, landmark names, splits
    DIR/<split>/samples.jsonl        one JSON record per sample, sorted by index
    DIR/<split>/000042.jpg           the photo
    DIR/<split>/000042_seg.png       class ids (8-bit)
    DIR/<split>/000042_uv.png        16-bit RGB: atlas u, v (x 65535) and garment class of
                                     every target-garment pixel, 0 elsewhere

Atlases are not written: each record holds its texture spec and the loader regenerates the
ground-truth atlas; the per-texel visibility follows from the UV map.

Usage: ``python -m services.factory.synth.dataset --out DIR --count N --seed S --split train
[--garment both] [--mode model|product] [--width 384 --height 512] [--workers 2]``.
Runs are resumable (finished samples are skipped) and shards run in parallel processes.
"""

import argparse
import hashlib
import json
import multiprocessing as mp
import time
from pathlib import Path

import cv2
import numpy as np
from pydantic import BaseModel, Field
from tqdm import tqdm

from api_schemas.garments import (
    GARMENT_CLASS,
    LANDMARK_NAMES,
    LEGACY_CLASS_NAMES,
    SEGMENTATION_CLASSES,
    Category,
    GarmentType,
)

GENERATOR_VERSION = 18  # 2: outfits (skirts, dresses, jackets as other), every worn supported garment a target
# 3: one-piece dresses (a bodice cut at the waist, mostly sleeveless, its skirt held out by it),
# product tops on hangers (sleeves hanging down, the hook in view)
# 4: tops of three lengths (cropped, regular, long to mid-thigh)
# 5: fewer, shorter long tops; flat tops with their sleeves laid down along the body
# 6: scoop and V necklines cut into tops and dress bodices (neck_front at the cut's lowest point)
# 7: waist-down framings (from the chest or the hips to the feet), as shops show bottoms;
# ankle-length trousers and capris (hems.py)
# 8: version 7 without its waist-down framings; arms that hang against the body (poses.ARMS_DOWN_MAX)
# 9: loose tops: sleeves wide at the cuff and boxy bodies (generator.LOOSE_SLEEVES, LOOSE_BODY)
# 10: product tops: more of them, more on hangers, sleeves hanging along the body (poses.HANGER_DOWN);
# bottoms on trouser hangers (generator.BOTTOM_CLIPS); skirts alone as class other (PRODUCT_SKIRTS).
# On-model splits are version 9's, byte for byte
# 11: on-model backdrops: rooms and streets (scenes.py), a third of them
# 12: a dress is one piece of one fabric (its bodice always reaches under its skirt, its skirt
# continues the bodice's pattern); skirts' uv seam at the back; long sleeves' cuffs hold no skirt out
# 13: on-model poses with the hands meeting in front of the hips (poses.MODES "hands_in_front")
# 14: product shots of a dress alone (taken back: docs/synthetic_data.md, "Version 14")
# 15: half the long sleeves run past the wrist (generator.LONG_CUFFS)
# 16: busier scenes (brick, tiles, curtains; bushes, cars, lettering, clothes racks; sharp more
# often); product backdrops on floors and mats (generator.PRODUCT_BACKGROUNDS)
# 17: camisoles: tank tops cut down to thin straps (straps.py); more long tank tops in product
# shots (generator.PRODUCT_LONG_TANKS)
# 18: half the long tops flare, 3-8 cm of ease at the hem (generator.LONG_FLARE)
SPLITS = {"train": 0, "val": 1, "test": 2, "holdout": 3}


class TextureRecord(BaseModel):
    family: str
    seed: int
    params: dict


class GarmentRecord(BaseModel):
    landmarks: list[list[float]]  # (l, 3): x, y in pixels, visibility 2/1/0
    texture: TextureRecord
    length: str | None = None  # tops: cropped, regular or long (generator.TOP_LENGTHS); trousers: hems.TROUSER_LENGTHS
    sleeves: str | None = None  # tops laid flat: spread or laid (generator.FLAT_SLEEVES)
    ease: dict[str, float] | None = None  # tops: the ease of the sleeves and body in metres (generator.LOOSE_*)
    reach: float | None = None  # long sleeves: metres they run past the drafted cuff (generator.LONG_CUFFS)


class SampleRecord(BaseModel):
    index: int = Field(ge=0)
    mode: str
    garments: dict[GarmentType, GarmentRecord]
    other: dict[str, TextureRecord] = {}  # garments worn as class other: a type, skirt, dress or jacket
    camera: dict
    pose: str
    body: dict[str, float]
    skin: list[float]
    hair: dict | None
    lighting: str
    background: str
    pushed_out: dict[str, float] = {}
    outfit: str = "separates"
    framing: str = "garments"


def sample_paths(split_dir: Path, index: int) -> dict[str, Path]:
    stem = f"{index:06d}"
    return {
        "image": split_dir / f"{stem}.jpg",
        "segmentation": split_dir / f"{stem}_seg.png",
        "uv": split_dir / f"{stem}_uv.png",
    }


# --- writing ------------------------------------------------------------------------------


def _config(args):
    from services.factory.synth.generator import Config

    kwargs = dict(width=args.width, height=args.height, garment=args.garment, mode=args.mode)
    for name in ("texture_families", "lighting", "bodies", "tops", "bottoms", "outfits"):
        value = getattr(args, name)
        if value:
            kwargs[name] = tuple(value.split(","))
    return Config(**kwargs)


def _shard(args, shard: int, shards: int, queue) -> None:
    from services.factory.synth.generator import Generator

    split_dir = Path(args.out) / args.split
    part = split_dir / f"samples-{shard:02d}.jsonl"
    done = {json.loads(line)["index"] for line in part.read_text().splitlines()} if part.exists() else set()
    generator = Generator(_config(args))
    with part.open("a") as log:
        for index in range(shard, args.count, shards):
            if index in done and all(p.exists() for p in sample_paths(split_dir, index).values()):
                queue.put(1)
                continue
            sample = generator.sample(args.seed * 4 + SPLITS[args.split], index)
            paths = sample_paths(split_dir, index)
            cv2.imwrite(str(paths["image"]), sample.image[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 92])
            fast_png = [cv2.IMWRITE_PNG_COMPRESSION, 1]
            cv2.imwrite(str(paths["segmentation"]), sample.segmentation, fast_png)
            cv2.imwrite(str(paths["uv"]), sample.uv[..., ::-1], fast_png)
            log.write(json.dumps(sample.record) + "\n")
            log.flush()
            queue.put(1)


def write_dataset(args) -> float:
    """Generate one split; returns samples per second of this run."""
    out = Path(args.out)
    split_dir = out / args.split
    meta_path = out / "dataset.json"
    meta = (
        json.loads(meta_path.read_text())
        if meta_path.exists()
        else {
            "generator_version": GENERATOR_VERSION,
            "classes": list(SEGMENTATION_CLASSES),
            "landmark_names": {g.value: list(LANDMARK_NAMES[g]) for g in GarmentType},
            "splits": {},
        }
    )
    if meta["generator_version"] != GENERATOR_VERSION:  # resuming would mix two worlds
        raise ValueError(
            f"{out} holds generator version {meta['generator_version']!r} data, this is version "
            f"{GENERATOR_VERSION}: remove it or write elsewhere"
        )
    split_dir.mkdir(parents=True, exist_ok=True)
    config = _config(args)
    meta["splits"][args.split] = {
        "seed": args.seed,
        "count": args.count,
        "config": {k: v for k, v in config.__dict__.items()},
    }
    meta_path.write_text(json.dumps(meta, indent=1) + "\n")
    shards = max(1, args.workers)
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    start = time.perf_counter()
    procs = [ctx.Process(target=_shard, args=(args, k, shards, queue)) for k in range(shards)]
    for p in procs:
        p.start()
    finished = 0
    with tqdm(total=args.count, desc=args.split, unit="sample", disable=not args.progress or None) as bar:
        while finished < args.count:
            try:
                done = queue.get(timeout=5)
            except Exception:
                if not any(p.is_alive() for p in procs):
                    break
                continue
            finished += done
            bar.update(done)
    for p in procs:
        p.join()
    if any(p.exitcode for p in procs):
        raise RuntimeError("a generator process failed; rerun to resume")
    merge_records(split_dir)
    return args.count / (time.perf_counter() - start)


def merge_records(split_dir: Path) -> None:
    """Merge the shards' logs into one ``samples.jsonl`` sorted by index."""
    records = {}
    for part in sorted(split_dir.glob("samples-*.jsonl")):
        for line in part.read_text().splitlines():
            record = json.loads(line)
            records[record["index"]] = line
    (split_dir / "samples.jsonl").write_text("".join(records[i] + "\n" for i in sorted(records)))


# --- reading ------------------------------------------------------------------------------


class DatasetSplit:
    """Read access to one split, validating every record."""

    def __init__(self, root: Path, split: str) -> None:
        self.root = Path(root)
        self.meta = json.loads((self.root / "dataset.json").read_text())
        if self.meta.get("generator_version") != GENERATOR_VERSION:
            raise ValueError(f"dataset version {self.meta.get('generator_version')!r}, expected {GENERATOR_VERSION}")
        classes = [LEGACY_CLASS_NAMES.get(c, c) for c in self.meta["classes"]]
        if classes != list(SEGMENTATION_CLASSES):
            raise ValueError(f"dataset classes {self.meta['classes']} differ from {SEGMENTATION_CLASSES}")
        self.dir = self.root / split
        lines = (self.dir / "samples.jsonl").read_text().splitlines()
        self.records = [SampleRecord.model_validate_json(line) for line in lines]
        self._texels: dict = {}

    def __len__(self) -> int:
        return len(self.records)

    def digest(self) -> str:
        """SHA-256 (hex, 16 digits) of the split's records and every file of its samples: two
        splits with one digest hold the same photos, whatever generator version wrote them."""
        h = hashlib.sha256((self.dir / "samples.jsonl").read_bytes())
        for record in self.records:
            for path in sample_paths(self.dir, record.index).values():
                h.update(path.read_bytes())
        return h.hexdigest()[:16]

    def __getitem__(self, i: int) -> dict:
        record = self.records[i]
        paths = sample_paths(self.dir, record.index)
        image = cv2.imread(str(paths["image"]), cv2.IMREAD_COLOR)
        seg = cv2.imread(str(paths["segmentation"]), cv2.IMREAD_UNCHANGED)
        uv = cv2.imread(str(paths["uv"]), cv2.IMREAD_UNCHANGED)
        if image is None or seg is None or uv is None:
            raise FileNotFoundError(f"sample {record.index} is incomplete in {self.dir}")
        uv = uv[..., ::-1]
        return {
            "record": record,
            "image": image[..., ::-1].copy(),
            "segmentation": seg,
            "uv": uv[..., :2].astype(np.float32) / 65535.0,
            "uv_garment": uv[..., 2].astype(np.uint8),
            "landmarks": {g: np.asarray(r.landmarks, np.float64) for g, r in record.garments.items()},
        }

    def atlas(self, i: int, garment: GarmentType, size: int = 512) -> np.ndarray:
        """The ground-truth atlas ``(size, size, 3) uint8`` of a sample's garment, regenerated."""
        from services.factory.synth.generator import render_atlas
        from services.factory.synth.textures import TextureSpec
        from services.pipeline.atlas import bleed_index
        from services.pipeline.template import load_template

        key = (garment, size)
        if key not in self._texels:
            t = load_template(garment)
            x, y, panel = t.texel_pattern(size)
            chest = (0.0, t.meta["measurements"].get("armpit_y", 1.0) - 0.1)
            self._texels[key] = (x, y, panel, chest, bleed_index(panel))
        x, y, panel, chest, bleed = self._texels[key]
        spec = TextureSpec(**self.records[i].garments[garment].texture.model_dump())
        return render_atlas(spec, x, y, panel, chest, bleed)

    def visibility(self, sample: dict, garment: GarmentType, size: int = 512) -> np.ndarray:
        """Atlas texels seen in the photo ``(size, size) bool``, from the UV map."""
        hit = sample["uv_garment"] == GARMENT_CLASS[garment]
        uv = sample["uv"][hit]
        seen = np.zeros((size, size), bool)
        seen[
            np.clip((uv[:, 1] * size).astype(int), 0, size - 1), np.clip((uv[:, 0] * size).astype(int), 0, size - 1)
        ] = True
        return seen


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description="Generate a synthetic catalog-photo split.")
    parser.add_argument("--out", required=True)
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--split", default="train", choices=list(SPLITS))
    parser.add_argument("--garment", default="both", choices=["both", *Category, *GarmentType], help="the targets")
    parser.add_argument("--tops", default="", help="top types worn, comma separated (default tshirt)")
    parser.add_argument("--bottoms", default="", help="bottom types worn, comma separated (default trousers)")
    parser.add_argument(
        "--outfits", default="", help="outfit styles of on-model photos, comma separated (default separates)"
    )
    parser.add_argument("--mode", default="model", choices=["model", "product"])
    parser.add_argument("--width", type=int, default=384)
    parser.add_argument("--height", type=int, default=512)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--texture-families", dest="texture_families", default="")
    parser.add_argument("--lighting", default="")
    parser.add_argument("--bodies", default="")
    parser.add_argument("--no-progress", dest="progress", action="store_false")
    return parser


def dataset_options(out: str | Path, **values: object) -> argparse.Namespace:
    """The command line's options for writing a split into ``out``: its defaults, then ``values``
    (for callers in Python: benchmarks, tests)."""
    args = _parser().parse_args(["--out", str(out), "--no-progress"])
    for name, value in values.items():
        if not hasattr(args, name):
            raise TypeError(f"no dataset option {name!r}")
        setattr(args, name, value)
    return args


def main(argv: list[str] | None = None) -> None:
    args = _parser().parse_args(argv)
    try:
        rate = write_dataset(args)
    except ValueError as e:
        raise SystemExit(f"dataset: {e}") from None
    print(f"{args.count} samples in {args.out}/{args.split}, {rate:.1f} samples/s")


if __name__ == "__main__":
    main()
