"""``make eval-real``: the shipped pipeline on real development photos (evaluation only).

Three sets, each run through ``Digitizer`` as the product runs it:

- ``model``: VITON model photos with LIP parsing maps (``--data``): IoU / precision / recall of
  our top class against upper clothes and of our bottom class against pants, and leak, the
  share of pixels we call garment that the reference calls background, skin, face or hair;
  and the texel leak: the share of the atlas texels taken from the photo whose pixel the
  reference calls background, skin, face or hair.
- ``product``: the VITON flat product photos with their garment masks: IoU / precision / recall
  of the garment (top or bottom pixels) against the mask, over all photos (``garment``) and over
  those whose mask passes ``plausible_mask`` (``garment_checked``).
- ``landmarks``: FashionAI photos with hand-placed landmarks (``--landmarks``), by category:
  NE / PCK@0.05 with the category asked for (``blouse`` -> top, all sleeve lengths; ``trousers``
  -> bottom, shorts too), the type the network chooses against a reference type read from the
  hand-placed points (``reference_type``), and for every category what ``auto`` finds (dresses
  and coats should be refused as unsupported, skirts should find no bottom).

Every photo is also digitized end to end (``auto``, as a client would, except for the FashionAI
blouses and trousers, whose category is asked for as for their NE) and the failures are counted
and listed; refusals (``no-garment``, ``unsupported-garment``) are counted apart. Prints tables,
writes ``reports/eval-real.json`` keyed set -> garment or category -> metric, and contact sheets
of the worst photos (ours left of each pair, the reference right) to ``build/eval-real/<set>.jpg``.
The photos are research-licensed: nothing made from them may be committed.

Usage: ``python -m services.factory.evaluation.eval_real --data data/real-dev --landmarks data/real-landmarks
[--count N]``
"""

import argparse
import csv
import heapq
import json
import re
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from PIL import Image
from tqdm import tqdm

from api_schemas.garments import CATEGORY_CLASS, CATEGORY_LANDMARKS, Category, GarmentType, SegmentationClass
from services.pipeline import atlas as codes
from services.pipeline.digitize import MODELS, Digitization, DigitizeError, DigitizeOptions, Digitizer
from services.pipeline.imageio import decode_image
from services.pipeline.landmarks import Prediction, letterbox
from services.pipeline.overlay import draw_overlay
from services.pipeline.transfer import TransferOptions
from services.pipeline.views import canonical_views
from services.settings import get_settings

ROOT = Path(__file__).resolve().parents[3]
GARMENT_CLASSES = list(CATEGORY_CLASS.values())

# LIP parsing ids -> our classes: upper clothes 5 -> top, pants 9 -> bottom, face 13 and
# arms / legs 14-17 -> skin, hair 2; hat, glove, sunglasses, dress, coat, socks, jumpsuit, scarf,
# skirt and shoes are garments we do not digitize (other).
LIP_TO_CLASS = np.full(256, SegmentationClass.other, np.uint8)
LIP_TO_CLASS[[0, 2, 5, 9]] = [
    SegmentationClass.background,
    SegmentationClass.hair,
    SegmentationClass.top,
    SegmentationClass.bottom,
]
LIP_TO_CLASS[[13, 14, 15, 16, 17]] = SegmentationClass.skin
LEAK_CLASSES = [SegmentationClass.background, SegmentationClass.skin, SegmentationClass.hair]
# plausible_mask: on the 300 VITON product photos it rejects 7 masks that keep under 0.7 of a red
# or pink garment (0.16 to 0.68; the others 0.93 and up) and 2 that fill the frame; white
# garments on white, nearly nothing off the backdrop, are not judged.
BACKDROP_STEP = 30  # max channel difference from the backdrop's colour that is the object
MASK_OBJECT = 0.1
MASK_COVER = 0.8
MASK_BORDER = 0.5
# A model photo's sleeves from its LIP map: the arms' skin (14, 15) over the upper clothes (5).
# Under LONG_ARMS the sleeves are long, over SHORT_ARMS short or none; between, no reference.
LIP_ARMS, LIP_UPPER = (14, 15), 5
LONG_ARMS, SHORT_ARMS = 0.12, 0.25

# Our landmark -> FashionAI's column. FashionAI's sides are the image's, ours the wearer's, so
# every pair swaps; hem_center and waist_center have no FashionAI point.
FASHIONAI_NAMES: dict[Category, dict[str, str]] = {
    Category.top: {
        "neck_left": "neckline_right",
        "neck_front": "center_front",
        "neck_right": "neckline_left",
        "shoulder_left": "shoulder_right",
        "cuff_left_outer": "cuff_right_out",
        "cuff_left_inner": "cuff_right_in",
        "armpit_left": "armpit_right",
        "hem_left": "top_hem_right",
        "hem_right": "top_hem_left",
        "armpit_right": "armpit_left",
        "cuff_right_inner": "cuff_left_in",
        "cuff_right_outer": "cuff_left_out",
        "shoulder_right": "shoulder_left",
    },
    Category.bottom: {
        "waist_left": "waistband_right",
        "waist_right": "waistband_left",
        "crotch": "crotch",
        "hem_left_outer": "bottom_right_out",
        "hem_left_inner": "bottom_right_in",
        "hem_right_inner": "bottom_left_in",
        "hem_right_outer": "bottom_left_out",
    },
}
# The category each FashionAI category is asked as ("blouse" holds every top, "trousers" shorts
# and culottes too: the network chooses the type).
CATEGORY_ASKED = {"blouse": Category.top, "trousers": Category.bottom}
CATEGORIES = ("blouse", "trousers", "skirt", "dress", "outwear")
# Reference types from the hand-placed points: sleeve (shoulder to outer cuff) over torso
# (shoulders to hem) for tops, leg (waist to outer hem) over rise (waist to crotch) for bottoms;
# between the bounds (three-quarter sleeves, culottes) no reference.
SLEEVE_RATIO = {GarmentType.tshirt: (0.0, 0.55), GarmentType.long_sleeve: (0.75, np.inf)}
LEG_RATIO = {GarmentType.shorts: (0.0, 2.6), GarmentType.trousers: (3.0, np.inf)}


@dataclass(frozen=True)
class LandmarkPhoto:
    path: Path
    category: str
    landmarks: dict[Category, np.ndarray]  # (l, 3) x, y, visibility 2/1/0 in our order; x, y nan where 0


def parse_point(cell: str) -> tuple[float, float, int]:
    """A FashionAI ``x_y_v`` cell (v 1 visible, 0 occluded, -1 absent) as x, y and our visibility
    (2 visible, 1 occluded, 0 absent; x, y nan then)."""
    x, y, v = (int(t) for t in cell.split("_"))
    return (float(x), float(y), v + 1) if v >= 0 else (np.nan, np.nan, 0)


def read_annotations(root: Path) -> list[LandmarkPhoto]:
    """``root/annotations.csv`` (FashionAI's format, image paths under ``root``) in our landmark order."""
    photos = []
    with open(root / "annotations.csv", newline="") as f:
        for row in csv.DictReader(f):
            marks = {}
            for c, names in FASHIONAI_NAMES.items():
                cells = [
                    parse_point(row[names[n]]) if n in names else (np.nan, np.nan, 0) for n in CATEGORY_LANDMARKS[c]
                ]
                marks[c] = np.array(cells, float)
            photos.append(LandmarkPhoto(root / row["image_id"], row["image_category"], marks))
    return photos


def reference_type(category: Category, points: np.ndarray) -> GarmentType | None:
    """The type that hand-placed points ``(l, 3)`` (our order, visibility 0 absent) describe, or
    None where they do not tell (a point missing, a length between the types)."""
    names = CATEGORY_LANDMARKS[category]
    at = {n: points[i] for i, n in enumerate(names)}
    here = {n for n, p in at.items() if p[2] > 0}

    def dist(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.hypot(*(a[:2] - b[:2])))

    if category is Category.top:
        cuffs = {n for n in names if n.startswith("cuff")}
        if not cuffs & here and {"shoulder_left", "shoulder_right", "armpit_left", "armpit_right"} <= here:
            return GarmentType.tank_top
        if not {"shoulder_left", "shoulder_right", "hem_left", "hem_right"} <= here:
            return None
        torso = dist((at["shoulder_left"] + at["shoulder_right"]) / 2, (at["hem_left"] + at["hem_right"]) / 2)
        sleeves = [
            dist(at[f"shoulder_{s}"], at[f"cuff_{s}_outer"]) for s in ("left", "right") if f"cuff_{s}_outer" in here
        ]
        ratio, bounds = (max(sleeves) / torso if sleeves and torso > 0 else None), SLEEVE_RATIO
    else:
        if not {"waist_left", "waist_right", "crotch"} <= here:
            return None
        waist = (at["waist_left"] + at["waist_right"]) / 2
        rise = dist(waist, at["crotch"])
        legs = [dist(waist, at[f"hem_{s}_outer"]) for s in ("left", "right") if f"hem_{s}_outer" in here]
        ratio, bounds = (max(legs) / rise if legs and rise > 0 else None), LEG_RATIO
    if ratio is None:
        return None
    return next((g for g, (lo, hi) in bounds.items() if lo <= ratio < hi), None)


def type_scores(pairs: list[tuple[GarmentType | None, GarmentType]]) -> dict:
    """Type accuracy over ``(reference, chosen)`` pairs with a reference, the confusion
    ``{reference: {chosen: n}}`` and the share of each chosen type over all photos."""
    known = [(r, c) for r, c in pairs if r is not None]
    confusion: dict[str, Counter] = {}
    for r, c in known:
        confusion.setdefault(r.value, Counter())[c.value] += 1
    chosen = Counter(c.value for _, c in pairs)
    return {
        "type_accuracy": sum(r == c for r, c in known) / len(known) if known else None,
        "type_reference_photos": len(known),
        "type_confusion": {r: dict(row) for r, row in sorted(confusion.items())},
        "types_chosen": {t: n / max(len(pairs), 1) for t, n in sorted(chosen.items())},
    }


GROSS = 0.1  # NE of a point put on the wrong part of the garment (a cuff at the elbow, a waist at the hips)


def landmark_errors(predicted: np.ndarray, truth: np.ndarray, width: int, height: int) -> np.ndarray:
    """NE of each landmark ``(l,) float``: predicted ``(l, >=2)`` against truth ``(l, 3)``, x over
    the width and y over the height; nan where the truth is not visible."""
    d = np.hypot((predicted[:, 0] - truth[:, 0]) / width, (predicted[:, 1] - truth[:, 1]) / height)
    return np.where(truth[:, 2] == 2, d, np.nan)


def summarize_errors(errors: np.ndarray, names: tuple[str, ...]) -> dict:
    """NE, PCK@0.05 and NE per landmark of errors ``(n, l) float`` (nan: not visible), and where
    the NE comes from: its median, the share of points off by more than ``GROSS`` (a point on
    the wrong part of the garment) and the NE of the other points."""
    flat = errors[~np.isnan(errors)]
    per = [column[~np.isnan(column)] for column in errors.T]
    near = flat[flat <= GROSS]
    return {
        "ne": float(flat.mean()) if flat.size else None,
        "pck05": float((flat < 0.05).mean()) if flat.size else None,
        "count": int(flat.size),
        "median_ne": float(np.median(flat)) if flat.size else None,
        "gross_share": float((flat > GROSS).mean()) if flat.size else None,
        "ne_within_gross": float(near.mean()) if near.size else None,
        "ne_per_landmark": {n: float(e.mean()) if e.size else None for n, e in zip(names, per, strict=True)},
    }


def errors_by_type(errors: np.ndarray, references: list[GarmentType | None], names: tuple[str, ...]) -> dict:
    """NE and PCK@0.05 of errors ``(n, l) float`` by the reference type of each photo
    (``references``, n; None: no reference), ``{type: {photos, ne, pck05}}``: the targets are
    set for short sleeves and trousers, and the category mixes in the others."""
    out = {}
    for t in sorted({r for r in references if r is not None}, key=lambda g: g.value):
        rows = [i for i, r in enumerate(references) if r is t]
        scores = summarize_errors(errors[rows], names)
        out[t.value] = {"photos": len(rows), "ne": scores["ne"], "pck05": scores["pck05"]}
    return out


def mask_counts(predicted: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Intersection, predicted and reference pixel counts ``(3,) int`` of two ``(h, w) bool`` masks."""
    return np.array([np.sum(predicted & reference), np.sum(predicted), np.sum(reference)])


def mask_scores(counts: np.ndarray) -> dict:
    """IoU, precision and recall of summed :func:`mask_counts` (0 where a denominator is 0)."""
    inter, pred, ref = (int(c) for c in counts)
    return {
        "iou": inter / max(pred + ref - inter, 1),
        "precision": inter / max(pred, 1),
        "recall": inter / max(ref, 1),
    }


# Pixels: a leak this near what the reference calls clothing lies on the garment's outline, where
# a parse at 192x256 (ours or the reference's) is a pixel or two off.
EDGE = 3


def class_leak_counts(segmentation: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """For each of ``GARMENT_CLASSES`` ``(c, 3) int``: the pixels we call that class that the
    reference calls background, skin or hair; those of them farther than ``EDGE`` pixels from
    all that the reference calls clothing (not on the garment's outline: a neck, a leg, a
    backdrop); and all pixels we call that class. ``segmentation``, ``reference`` ``(h, w)``
    class ids."""
    leaked = np.isin(reference, LEAK_CLASSES)
    far = cv2.distanceTransform(leaked.astype(np.uint8), cv2.DIST_L2, 3) > EDGE
    rows = []
    for cls in GARMENT_CLASSES:
        ours = segmentation == cls
        rows.append([np.sum(ours & leaked), np.sum(ours & leaked & far), np.sum(ours)])
    return np.array(rows)


def leak_totals(by_class: np.ndarray) -> np.ndarray:
    """The pixels we call garment that the reference calls background, skin or hair, and all
    pixels we call garment ``(2,) int``, from :func:`class_leak_counts` rows ``(c, 3)``."""
    return by_class[:, [0, 2]].sum(axis=0)


def texel_leak_counts(result: Digitization, reference: np.ndarray, options: DigitizeOptions) -> np.ndarray:
    """Atlas texels taken from the photo whose photo pixel the reference (our classes, at the
    photo's size) calls background, skin or hair, and all texels taken from it ``(2,) int``:
    what goes into the texture that is not the garment, through the front warp the transfer
    used."""
    out = np.zeros(2, int)
    h, w = reference.shape
    for g, garment in result.garments.items():
        views = canonical_views(g, options.atlas_size)
        xy = garment.warp.at(views.texel_xy)[garment.source == codes.SEEN]
        xy = xy[np.isfinite(xy).all(axis=1)]
        labels = reference[np.clip(xy[:, 1].astype(int), 0, h - 1), np.clip(xy[:, 0].astype(int), 0, w - 1)]
        out += [int(np.isin(labels, LEAK_CLASSES).sum()), len(labels)]
    return out


def long_sleeves(lip: np.ndarray) -> bool | None:
    """Whether a LIP parsing map ``(h, w)`` shows long sleeves (True), short ones or none
    (False), or does not tell (None: no upper clothes, or arm skin between the bounds)."""
    upper = int((lip == LIP_UPPER).sum())
    if upper == 0:
        return None
    arms = int(np.isin(lip, LIP_ARMS).sum()) / upper
    return True if arms < LONG_ARMS else False if arms > SHORT_ARMS else None


def sleeve_scores(pairs: list[tuple[bool, GarmentType]]) -> dict:
    """Long or not, against ``(reference long_sleeves, type chosen)`` pairs of found tops."""
    confusion = Counter((("long" if r else "short or none"), c.value) for r, c in pairs)
    return {
        "sleeve_accuracy": sum(r == (c is GarmentType.long_sleeve) for r, c in pairs) / len(pairs) if pairs else None,
        "sleeve_photos": len(pairs),
        "sleeve_confusion": {f"{r} -> {c}": n for (r, c), n in sorted(confusion.items())},
    }


def auto_shares(found: list[list[GarmentType]]) -> dict:
    """Shares of photos where ``auto`` found a top, a bottom, nothing (``found``: the types of each photo)."""
    n = max(len(found), 1)
    return {
        "auto_top": sum(any(g.category == Category.top for g in f) for f in found) / n,
        "auto_bottom": sum(any(g.category == Category.bottom for g in f) for f in found) / n,
        "auto_nothing": sum(not f for f in found) / n,
    }


@dataclass
class Outcomes:
    """End-to-end digitizations of a set: successes, refusals (``auto`` found nothing, which
    ``Digitizer`` answers with a ``DigitizeError`` coded ``no-garment`` or ``unsupported-garment``;
    ``unsupported`` counts the latter) and failures (any other error)."""

    garment: str
    digitized: int = 0
    refused: int = 0
    unsupported: int = 0
    failed: list[dict] = field(default_factory=list)

    def run(
        self, digitizer: Digitizer, name: str, image: np.ndarray, auto: Prediction, options: DigitizeOptions
    ) -> Digitization | None:
        """The digitization, or None (counted as refused or failed)."""
        try:
            result = digitizer.digitize(image, self.garment, options=options)
            self.digitized += 1
            return result
        except DigitizeError as exc:
            if self.garment == "auto" and not auto.garments:
                self.refused += 1
                self.unsupported += exc.code == "unsupported-garment"
            else:
                self.failed.append({"photo": name, "error": f"DigitizeError: {exc}"})
        except Exception as exc:  # a bug, not the photo's fault: counted with its type, not fatal here
            self.failed.append({"photo": name, "error": f"{type(exc).__name__}: {exc}"})
        return None

    def report(self) -> dict:
        return {
            "digitize_garment": self.garment,
            "digitized": self.digitized,
            "refused": self.refused,
            "unsupported": self.unsupported,
            "failures": len(self.failed),
            "failed": self.failed,
        }


Drawing = tuple[np.ndarray, dict]  # (h, w) class ids, {garment: (l, >=3) x, y, visibility, ...}


class WorstPhotos:
    """The ``count`` lowest-scored photos of a set, each kept as ours beside the reference, fitted
    in ``size`` x ``size`` with its label printed on ours (a bounded heap: sets can be large)."""

    def __init__(self, count: int = 24, size: int = 256) -> None:
        self.count, self.size, self.seen = count, size, 0
        self.heap: list[tuple[float, int, np.ndarray]] = []  # (-score, arrival, (size, 2 * size + 8, 3))

    def add(self, score: float, label: str, image: np.ndarray, ours: Drawing, reference: Drawing) -> None:
        """``image (h, w, 3) uint8`` with our segmentation and landmarks, and with the reference's."""
        if len(self.heap) == self.count and -score <= self.heap[0][0]:
            return
        left, right = (self.draw(image, *d) for d in (ours, reference))
        for colour, width in (((0, 0, 0), 3), ((255, 255, 255), 1)):
            cv2.putText(left, label, (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.38, colour, width, cv2.LINE_AA)
        pair = np.hstack([left, right, np.full((self.size, 8, 3), 255, np.uint8)])
        self.seen += 1
        item = (-score, self.seen, pair)  # the arrival breaks ties: arrays do not compare
        if len(self.heap) < self.count:
            heapq.heappush(self.heap, item)
        else:
            heapq.heapreplace(self.heap, item)

    def draw(self, image: np.ndarray, segmentation: np.ndarray, landmarks: dict) -> np.ndarray:
        """The overlay drawn at the tile's size (landmark dots stay visible on large photos)."""
        h, w = image.shape[:2]
        k = self.size / max(h, w)
        small = cv2.resize(image, (round(w * k), round(h * k)), interpolation=cv2.INTER_AREA)
        classes = cv2.resize(segmentation.astype(np.uint8), small.shape[1::-1], interpolation=cv2.INTER_NEAREST)
        marks = {g: np.column_stack([pts[:, :2] * k, pts[:, 2:]]) for g, pts in landmarks.items()}
        return letterbox(draw_overlay(small, classes, marks), (self.size, self.size))[0]

    def sheet(self, columns: int = 4) -> np.ndarray:
        """The photos, lowest score first, ``columns`` pairs a row:
        ``(rows * size, columns * (2 * size + 8), 3) uint8``."""
        pairs = [pair for _, _, pair in sorted(self.heap, key=lambda item: (-item[0], item[1]))]
        pairs += [np.full_like(pairs[0], 255)] * (-len(pairs) % columns)
        return np.vstack([np.hstack(pairs[r : r + columns]) for r in range(0, len(pairs), columns)])


def read_rgb(path: Path) -> np.ndarray:
    settings = get_settings()
    return decode_image(path.read_bytes(), max_pixels=settings.max_pixels, min_side=settings.min_side)


def evaluate_model(
    digitizer: Digitizer, root: Path, ids: list[str], options: DigitizeOptions
) -> tuple[dict, WorstPhotos]:
    """The ``model`` set: segmentation against the LIP maps, auto detection, digitizations."""
    counts = {c: np.zeros(3, int) for c in Category}
    texel_leak = np.zeros(2, int)
    by_class = np.zeros((len(GARMENT_CLASSES), 3), int)
    found, sleeves, worst = [], [], WorstPhotos()
    outcomes = Outcomes("auto")
    top = CATEGORY_CLASS[Category.top]
    for i in tqdm(ids, desc="model photos", unit="photo", disable=None, leave=False):
        image = read_rgb(root / "image" / f"{i}_0.jpg")
        lip = np.asarray(Image.open(root / "image-parse" / f"{i}_0.png"))
        reference = LIP_TO_CLASS[lip]
        pred = digitizer.landmarks.predict(image, "auto")
        found.append(pred.garments)
        chosen = [g for g in pred.garments if g.category is Category.top]
        if chosen and (long := long_sleeves(lip)) is not None:
            sleeves.append((long, chosen[0]))
        for c in Category:
            counts[c] += mask_counts(pred.segmentation == CATEGORY_CLASS[c], reference == CATEGORY_CLASS[c])
        photo = class_leak_counts(pred.segmentation, reference)
        by_class += photo
        photo_leak = leak_totals(photo)
        iou = mask_scores(mask_counts(pred.segmentation == top, reference == top))["iou"]
        label = f"{i} IoU {iou:.2f} leak {photo_leak[0] / max(photo_leak[1], 1):.2f}"
        worst.add(iou, label, image, (pred.segmentation, pred.landmarks), (reference, {}))
        result = outcomes.run(digitizer, i, image, pred, options)
        if result is not None:
            texel_leak += texel_leak_counts(result, reference, options)
    report: dict = {c.value: mask_scores(counts[c]) for c in Category}
    for c in Category:
        leaked, far, ours = by_class[GARMENT_CLASSES.index(CATEGORY_CLASS[c])]
        report[c.value] |= {"leak": leaked / max(ours, 1), "leak_off_edge": far / max(ours, 1)}
    report["top"] |= sleeve_scores(sleeves)
    leak = leak_totals(by_class)
    report["all"] = {
        "photos": len(ids),
        "leak": leak[0] / max(leak[1], 1),
        "leak_off_edge": by_class[:, 1].sum() / max(leak[1], 1),
        "texel_leak": texel_leak[0] / max(texel_leak[1], 1),
        **auto_shares(found),
        **outcomes.report(),
    }
    return report, worst


def plausible_mask(image: np.ndarray, mask: np.ndarray) -> bool:
    """Whether a product photo's reference ``mask (h, w) bool`` can be right for ``image (h, w, 3)
    uint8``, judged from the photo alone (never from our prediction): it covers at least
    ``MASK_COVER`` of the pixels clearly off the backdrop (the border's median colour) where those
    are at least ``MASK_OBJECT`` of the photo, and at most ``MASK_BORDER`` of the photo's border.
    Some VITON masks keep only a red or pink garment's shadows, or are the whole frame."""
    border = np.concatenate([image[0], image[-1], image[:, 0], image[:, -1]]).astype(np.int16)
    off = np.abs(image.astype(np.int16) - np.median(border, axis=0)).max(axis=2) > BACKDROP_STEP
    off = cv2.morphologyEx(off.astype(np.uint8), cv2.MORPH_OPEN, np.ones((5, 5), np.uint8)).astype(bool)
    edge = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
    missed = off.mean() >= MASK_OBJECT and (mask & off).sum() < MASK_COVER * off.sum()
    return not missed and edge.mean() <= MASK_BORDER


def evaluate_product(
    digitizer: Digitizer, root: Path, ids: list[str], options: DigitizeOptions
) -> tuple[dict, WorstPhotos]:
    """The ``product`` set: garment pixels against the cloth masks, auto detection, digitizations."""
    counts, checked, implausible = np.zeros(3, int), np.zeros(3, int), []
    found, worst = [], WorstPhotos()
    outcomes = Outcomes("auto")
    for i in tqdm(ids, desc="product photos", unit="photo", disable=None, leave=False):
        image = read_rgb(root / "cloth" / f"{i}_1.jpg")
        mask = np.asarray(Image.open(root / "cloth-mask" / f"{i}_1.jpg").convert("L")) > 127
        pred = digitizer.landmarks.predict(image, "auto")
        found.append(pred.garments)
        photo = mask_counts(np.isin(pred.segmentation, GARMENT_CLASSES), mask)
        counts += photo
        plausible = plausible_mask(image, mask)
        checked += photo if plausible else 0
        implausible += [] if plausible else [i]
        iou = mask_scores(photo)["iou"]
        label = f"{i} IoU {iou:.2f}{'' if pred.garments else ' refused'}{'' if plausible else ' bad mask'}"
        reference = np.where(mask, SegmentationClass.top, SegmentationClass.background)
        worst.add(iou, label, image, (pred.segmentation, pred.landmarks), (reference, {}))
        outcomes.run(digitizer, i, image, pred, options)
    report = {
        "garment": mask_scores(counts),
        "garment_checked": mask_scores(checked),
        "all": {"photos": len(ids), "implausible_masks": implausible, **auto_shares(found), **outcomes.report()},
    }
    return report, worst


def evaluate_landmarks(
    digitizer: Digitizer, photos: list[LandmarkPhoto], options: DigitizeOptions
) -> tuple[dict, WorstPhotos]:
    """The ``landmarks`` set by category: NE with the garment forced, auto detection, digitizations."""
    report, worst = {}, WorstPhotos()
    for category in CATEGORIES:
        mine = [p for p in photos if p.category == category]
        if not mine:
            continue
        asked = CATEGORY_ASKED.get(category)
        errors, found, types = [], [], []
        outcomes = Outcomes(asked.value if asked else "auto")
        for p in tqdm(mine, desc=category, unit="photo", disable=None, leave=False):
            image = read_rgb(p.path)
            h, w = image.shape[:2]
            auto = digitizer.landmarks.predict(image, "auto")
            found.append(auto.garments)
            if asked is not None:
                (garment, guess), *_ = digitizer.landmarks.predict(image, asked).landmarks.items()
                truth = p.landmarks[asked]
                types.append((reference_type(asked, truth), garment))
                errors.append(landmark_errors(guess, truth, w, h))
                if not np.isnan(errors[-1]).all():
                    ne = float(np.nanmean(errors[-1]))
                    worst.add(
                        -ne,
                        f"{category} NE {ne:.3f} auto {'+'.join(g.category for g in auto.garments) or 'nothing'}",
                        image,
                        (auto.segmentation, {garment: guess}),
                        (np.zeros((h, w), np.uint8), {garment: truth}),
                    )
            outcomes.run(digitizer, p.path.name, image, auto, options)
        entry = {"photos": len(mine), **auto_shares(found)}
        if asked is not None:
            names = CATEGORY_LANDMARKS[asked]
            entry = {
                "garment": asked.value,
                **summarize_errors(np.array(errors), names),
                "by_reference_type": errors_by_type(np.array(errors), [r for r, _ in types], names),
                **type_scores(types),
                **entry,
            }
        report[category] = entry | outcomes.report()
    return report, worst


def print_tables(report: dict) -> None:
    print(f"\n{'set':<10}{'class':<10}{'IoU':>7}{'prec':>7}{'recall':>7}{'leak':>7}{f'>{EDGE}px':>7}")
    for s in ("model", "product"):
        for name, m in report.get(s, {}).items():
            if name != "all":
                leak = f"{m['leak']:>7.3f}{m['leak_off_edge']:>7.3f}" if "leak" in m else ""
                print(f"{s:<10}{name:<10}{m['iou']:>7.3f}{m['precision']:>7.3f}{m['recall']:>7.3f}{leak}")
    top = report.get("model", {}).get("top", {})
    if top.get("sleeve_accuracy") is not None:
        print(
            f"model photos: long sleeves or not (LIP arm skin) {top['sleeve_accuracy']:.3f} of "
            f"{top['sleeve_photos']} found tops; {top['sleeve_confusion']}"
        )
    bad = report.get("product", {}).get("all", {}).get("implausible_masks")
    if bad is not None:
        print(f"product photos: {len(bad)} masks fail plausible_mask, left out of garment_checked: {', '.join(bad)}")
    if "texel_leak" in report.get("model", {}).get("all", {}):
        print(f"model photos: texture texels from background, skin or hair {report['model']['all']['texel_leak']:.4f}")
    print(f"\n{'landmarks':<10}{'garment':<10}{'NE':>8}{'PCK@.05':>9}{'points':>8}")
    for category, m in report.get("landmarks", {}).items():
        if "ne" in m:
            print(f"{category:<10}{m['garment']:<10}{m['ne']:>8.4f}{m['pck05']:>9.3f}{m['count']:>8}")
            print(
                f"  median NE {m['median_ne']:.4f}; {m['gross_share']:.3f} of the points off by more than {GROSS}, "
                f"the others' NE {m['ne_within_gross']:.4f}"
            )
            accuracy = "-" if m["type_accuracy"] is None else f"{m['type_accuracy']:.3f}"
            print(
                f"  type accuracy {accuracy} on {m['type_reference_photos']} photos with a reference type; "
                f"confusion {m['type_confusion']}; chosen {m['types_chosen']}"
            )
            cells = ", ".join(f"{n} {v:.3f}" for n, v in m["ne_per_landmark"].items() if v is not None)
            print(f"  per landmark: {cells}")
            cells = ", ".join(
                f"{t} {v['ne']:.4f} ({v['photos']})" for t, v in m["by_reference_type"].items() if v["ne"] is not None
            )
            print(f"  NE by reference type: {cells}")
    head = f"{'set':<20}{'photos':>7}{'top':>8}{'bottom':>8}{'nothing':>8}{'garment':>10}{'done':>6}{'refused':>8}"
    print(f"\nauto finds (share of photos); end-to-end digitization (photos)\n{head}{'unsupp':>7}{'failed':>7}")
    rows = [(s, report[s]["all"]) for s in ("model", "product") if s in report]
    rows += [(f"landmarks/{c}", m) for c, m in report.get("landmarks", {}).items()]
    for name, m in rows:
        print(
            f"{name:<20}{m['photos']:>7}{m['auto_top']:>8.3f}{m['auto_bottom']:>8.3f}{m['auto_nothing']:>8.3f}"
            f"{m['digitize_garment']:>10}{m['digitized']:>6}{m['refused']:>8}{m['unsupported']:>7}{m['failures']:>7}"
        )
        kinds = Counter(re.sub(r"\d+(\.\d+)?", "N", f["error"]) for f in m["failed"])
        for kind, n in kinds.most_common():
            print(f"  {n:>4} x {kind}")


def write_card(report: dict, path: Path, model: Path) -> None:
    """The real-photo figures of ``report`` as a markdown card (figures only: no photo, no
    picture made from one, goes into the repository). The sections of an existing card from
    its first ``##`` heading on are notes written by hand and are kept after the figures."""
    lines = [
        f"# {model.name} on real photos (`make eval-real`)",
        "",
        "Development sets extracted by `../shared/tools/` (research licence: evaluation only, never",
        "committed); `reports/eval-real.json` holds every figure. Segmentation against reference",
        "parsing maps; leak is the share of the pixels we call a garment that the reference calls",
        f"background, skin or hair, and off the edge the share of them farther than {EDGE} px from all it",
        "calls clothing (not on the garment's outline).",
        "",
        f"| set | class | IoU | precision | recall | leak | leak off the edge (> {EDGE} px) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name in ("model", "product"):
        for cls, m in report.get(name, {}).items():
            if cls != "all":
                leak = f"{m['leak']:.3f} | {m['leak_off_edge']:.3f}" if "leak" in m else "- | -"
                lines.append(f"| {name} | {cls} | {m['iou']:.3f} | {m['precision']:.3f} | {m['recall']:.3f} | {leak} |")
    every = report.get("model", {}).get("all", {})
    if "leak_off_edge" in every:
        lines += [
            "",
            f"Leak over both garments (the share of all pixels we call garment): {every['leak']:.3f}, off the edge "
            f"{every['leak_off_edge']:.3f}.",
        ]
    bad = report.get("product", {}).get("all", {}).get("implausible_masks")
    if bad is not None:
        lines += [
            "",
            f"`garment_checked`: the product photos whose mask passes `plausible_mask` ({len(bad)} left out: "
            f"{', '.join(bad) or 'none'}).",
        ]
    if "texel_leak" in report.get("model", {}).get("all", {}):
        lines += [
            "",
            f"Texture texels taken from pixels the reference calls background, skin or hair (model photos, "
            f"digitized ones): {report['model']['all']['texel_leak']:.4f} of the texels taken from the photo.",
        ]
    top = report.get("model", {}).get("top", {})
    if top.get("sleeve_accuracy") is not None:
        confusion = "; ".join(f"{k} {n}" for k, n in top["sleeve_confusion"].items())
        lines += [
            "",
            f"Long sleeves or not on the model photos (the reference from the LIP map: arm skin under "
            f"{LONG_ARMS} of the upper clothes long, over {SHORT_ARMS} short or none): "
            f"{top['sleeve_accuracy']:.3f} of {top['sleeve_photos']} found tops ({confusion}).",
        ]
    lines += ["", "Landmarks (FashionAI, hand-placed), the category asked for:", ""]
    lines += ["| category | NE | PCK@0.05 | points | type accuracy (photos with a reference) | types chosen |"]
    lines += ["| --- | --- | --- | --- | --- | --- |"]
    for category, m in report.get("landmarks", {}).items():
        if m.get("ne") is not None:
            accuracy = "-" if m["type_accuracy"] is None else f"{m['type_accuracy']:.3f}"
            chosen = ", ".join(f"{t} {v:.2f}" for t, v in m["types_chosen"].items())
            lines.append(
                f"| {category} | {m['ne']:.4f} | {m['pck05']:.3f} | {m['count']} | "
                f"{accuracy} ({m['type_reference_photos']}) | {chosen} |"
            )
    lines += ["", f"Where the NE comes from: points off by more than {GROSS} (on the wrong part of the garment):", ""]
    lines += [f"| category | median NE | points off by more than {GROSS} | NE of the other points |"]
    lines += ["| --- | --- | --- | --- |"]
    for category, m in report.get("landmarks", {}).items():
        if m.get("median_ne") is not None:
            lines.append(f"| {category} | {m['median_ne']:.4f} | {m['gross_share']:.3f} | {m['ne_within_gross']:.4f} |")
    lines += ["", "Landmark NE by the type the hand-placed points describe (sleeve or leg length; photos):", ""]
    lines += ["| category | type | photos | NE | PCK@0.05 |", "| --- | --- | --- | --- | --- |"]
    for category, m in report.get("landmarks", {}).items():
        for t, v in m.get("by_reference_type", {}).items():
            if v["ne"] is not None:
                lines.append(f"| {category} | {t} | {v['photos']} | {v['ne']:.4f} | {v['pck05']:.3f} |")
    lines += ["", "What `auto` finds and what end-to-end digitization does (photos):", ""]
    lines += ["| set | photos | top | bottom | nothing | digitized | refused | unsupported | failed |"]
    lines += ["| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    rows = [(s, report[s]["all"]) for s in ("model", "product") if s in report]
    rows += [(f"landmarks/{c}", m) for c, m in report.get("landmarks", {}).items()]
    for name, m in rows:
        lines.append(
            f"| {name} | {m['photos']} | {m['auto_top']:.3f} | {m['auto_bottom']:.3f} | {m['auto_nothing']:.3f} | "
            f"{m['digitized']} | {m['refused']} | {m['unsupported']} | {m['failures']} |"
        )
    notes = ""
    if path.exists():  # the card's own sections (## headings) are written by hand: they stay
        old = path.read_text()
        notes = old[old.index("\n## ") :] if "\n## " in old else ""
    path.write_text("\n".join(lines) + "\n" + notes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", type=Path, required=True, help="VITON photos (real_dev_set.sh)")
    parser.add_argument("--landmarks", type=Path, required=True, help="FashionAI photos (real_landmarks_dev_set.sh)")
    parser.add_argument("--count", type=int, default=None, help="at most this many photos a set / category")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--sheets", type=Path, default=ROOT / "build" / "eval-real", help="contact sheets (JPEG)")
    parser.add_argument("--card", type=Path, default=None, help="also write the figures as a markdown card here")
    parser.add_argument("--model", type=Path, default=MODELS / "landmarks.onnx", help="the landmark network")
    parser.add_argument("--out", type=Path, default=ROOT / "reports" / "eval-real.json", help="the report (JSON)")
    parser.add_argument(
        "--no-dense", action="store_true", help="warp by the landmarks and outline alone (no dense correspondence)"
    )
    args = parser.parse_args()
    digitizer = Digitizer(landmark_model=args.model, threads=args.threads)
    options = DigitizeOptions(transfer=TransferOptions(dense=not args.no_dense))
    ids = (args.data / "index.txt").read_text().split()[: args.count]
    photos = read_annotations(args.landmarks)
    if args.count is not None:
        photos = [p for c in CATEGORIES for p in [p for p in photos if p.category == c][: args.count]]
    report, sheets = {}, {}
    for name, run in (
        ("model", lambda: evaluate_model(digitizer, args.data, ids, options)),
        ("product", lambda: evaluate_product(digitizer, args.data, ids, options)),
        ("landmarks", lambda: evaluate_landmarks(digitizer, photos, options)),
    ):
        t = time.perf_counter()
        report[name], sheets[name] = run()
        print(f"{name}: {time.perf_counter() - t:.0f} s", flush=True)
    print_tables(report)
    out = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n")
    args.sheets.mkdir(parents=True, exist_ok=True)
    for name, worst in sheets.items():
        if worst.heap:
            path = args.sheets / f"{name}.jpg"
            cv2.imwrite(str(path), worst.sheet()[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 88])
            print(f"wrote {path}")
    print(f"wrote {out}")
    if args.card is not None:
        write_card(report, args.card, args.model)
        print(f"wrote {args.card}")


if __name__ == "__main__":
    main()
