"""Landmark and segmentation inference with the ONNX network: pre- and post-processing.

numpy/OpenCV only. Coordinates are photo pixels (x right, y down, pixel centres at +0.5).
The network sees the photo letterboxed to its input size; heatmaps are decoded with the
soft-argmax of training and mapped back through the letterbox.
"""

from dataclasses import dataclass, field, replace
from typing import NamedTuple

import cv2
import numpy as np

from api_schemas.garments import (
    CATEGORY_CLASS,
    CATEGORY_LANDMARKS,
    CATEGORY_TYPES,
    DEFAULT_TYPE,
    Category,
    GarmentType,
    SegmentationClass,
)
from services.pipeline.hem import reclaim_hem
from services.pipeline.lookalike import relabel_lookalikes
from services.pipeline.onnx_session import cpu_session
from services.pipeline.parse_refine import refine_labels
from services.pipeline.pieces import merge_pieces

# Heatmap channels: the top's landmarks, then the bottom's.
_TOP = len(CATEGORY_LANDMARKS[Category.top])
CHANNELS = {
    Category.top: slice(0, _TOP),
    Category.bottom: slice(_TOP, _TOP + len(CATEGORY_LANDMARKS[Category.bottom])),
}
SOFT_ARGMAX_BETA = 20.0  # sharpness of the soft-argmax on heatmaps in [0, 1], shared with training
# Cells under this share of a map's maximum carry no weight in its soft-argmax (decode_heatmaps).
# On the real FashionAI photos (round (o)'s network) the whole map gave NE 0.0911 / 0.0818
# (blouses / trousers), 0.1 of the peak 0.0870 / 0.0690, 0.05 0.0867 / 0.0695, 0.25 0.0873 / 0.0689.
PEAK_FLOOR = 0.1
# The type logits of each category: its types in ``CATEGORY_TYPES`` order, categories in turn.
TYPE_LOGITS = {
    Category.top: slice(0, len(CATEGORY_TYPES[Category.top])),
    Category.bottom: slice(len(CATEGORY_TYPES[Category.top]), sum(len(t) for t in CATEGORY_TYPES.values())),
}
# A forced type is questioned (a warning) when the network gives another type at least this.
CONTRADICT_CONFIDENCE = 0.9
# ``auto`` needs this median heatmap peak of a category to find it. Plain backdrops score at most
# 0.28; on real catalog photos of tops the peak is lower than on ours (0.45 found 64 % of them,
# 0.40 finds 85 %), and on the synthetic test splits 0.40 scores as 0.45 (auto right 0.845 / 0.829).
MIN_GARMENT_CONFIDENCE = 0.40
# ``auto`` also needs the presence head (a network that has one) to give a supported garment of
# the category this probability: the parse and the heatmaps see a dress's bodice as a top and a
# skirt as a bottom. On the synthetic val split the head is sure (keeping 0.99 of the targets
# takes 0.20 for tops, 0.59 for bottoms, and lets 27 % of the dresses and 8 % of the skirts
# through); on real photos it is not, and only its surest "no" is used. With 0.02 / 0.1, `make
# eval-real` refuses 8 more of 200 FashionAI skirts and finds the bottom of 7 fewer of 200
# trousers; a top's threshold of 0.05 refuses 6 more of the 300 real model photos, 0.2 / 0.2 14
# more (and 49 more dresses, 18 more skirts).
MIN_PRESENCE: dict[Category, float] = {Category.top: 0.02, Category.bottom: 0.1}
# A photo with no one in it (skin and hair under PRODUCT_PERSON of the parse: a product shot)
# finds a top from a median peak of PRODUCT_CONFIDENCE where the parse gives it PRODUCT_AREA of
# the photo: real flat and hanging tops peak lower than worn ones (46 of the 59 real product
# tops that 0.40 missed peak at 0.30 to 0.40), plain backdrops at most 0.28. Of 578 FashionAI
# dresses, skirts and coats it finds a top in 20 more (14 of them flat skirts).
PRODUCT_PERSON = 0.01
PRODUCT_AREA = 0.2
PRODUCT_CONFIDENCE = 0.30
# The categories whose type the network's type head chooses. On real photos (make eval-real,
# FashionAI photos with a reference type from their hand-placed points) its bottom types are
# right for 0.69 of 179 trousers and shorts (always "trousers": 0.52), its top types for 0.18 of
# 176 blouses, most long sleeves called tank tops, confidently (0.10 above 0.9): tops keep
# their category's default type until a network earns it.
TYPE_HEAD_CATEGORIES = frozenset({Category.bottom})
# Types the head chooses in a category it is not trusted on, where it gives them at least this.
# Its long-sleeve probability tells long sleeves apart even where its choice among all three
# types does not. Swept on the shipped network (generator version 9), long sleeves or not right
# on the real model photos (LIP arm skin over upper clothes under 0.12 or over 0.25, 241 tops)
# / FashionAI long-sleeve blouses called long (of 160) / synthetic test tops called long wrongly
# (of 248): 0.4: 0.880 / 89 / 2; 0.3: 0.925 / 105 / 3; 0.2: 0.942 / 123 / 3; 0.15: 0.950 / 133 / 4.
# Tank tops from 0.95: on the 183 real model photos with short sleeves or none, 47 reach it and
# 45 of them are sleeveless (looked at); from 0.9 sleeved tops join and 2 of 66 long sleeves
# (8 from 0.8).
SURE_TYPES: dict[Category, dict[GarmentType, float]] = {
    Category.top: {GarmentType.long_sleeve: 0.2, GarmentType.tank_top: 0.95}
}
# Subtracted from the parse's ``other`` logit before a class is chosen. The synthetic world dresses
# many of its people in skirts, dresses and jackets; real catalog photos are mostly the target
# garments, and the network sends the unfamiliar ones (tunics, big prints, stripes) to ``other``
# (4.7 % of real upper clothes, 19.7 % of real pants). Swept with version 9 on the first 150 real
# model photos (top IoU / bottom IoU / leak / product IoU): 0: 0.867 / 0.701 / 0.033 / 0.891; 0.5:
# 0.876 / 0.706 / 0.036 / 0.901; 1: 0.877 / 0.723 / 0.037 / 0.903; 2: 0.877 / 0.738 / 0.038 / 0.906
# (bottom precision 0.84 -> 0.80); checked on the other 150, 0 -> 1: 0.879 -> 0.881 / 0.691 ->
# 0.746 / 0.037 -> 0.039 / 0.896 -> 0.900. With version 9 + 4 (trained to call targets `other`
# less), first 150, 0 -> 1: 0.879 -> 0.883 / 0.731 -> 0.736 / 0.035 -> 0.036 / 0.909 -> 0.910.
# Auto detection is the heatmaps' (FashionAI skirts, dresses and coats found as often as before).
OTHER_BIAS = 1.0
# Sure types worn on bare arms: chosen only where the parse shows skin over at least this share
# of the garment's area. The head gives flat sleeved sweaters a tank top's probability (7 of
# 170 FashionAI blouses over 0.95, skin 0 to 0.16 of the top), while the real model photos'
# tank tops show 0.53 to 1.8.
BARE_ARMS: dict[GarmentType, float] = {GarmentType.tank_top: 0.3}
# A photo wider than the network's input by more than this also runs as its centre window of the
# input's aspect, at full height, and the view whose landmarks the network is surer of is kept.
# Letterboxed whole, a square catalog photo shows its garments at three quarters of the scale the
# network knows best; cut to the centre, a flat lay loses its sleeves. On the 200 FashionAI blouses
# / 200 trousers (square most of them, version 10 + 4): whole NE 0.1155 / 0.0943; always the centre
# 0.1035 / 0.0945; the surer view 0.0991 / 0.0881. What ``auto`` finds stays the whole photo's: the
# centre view finds more of everything, tops 161 -> 177 of the blouses but also of 200 skirts,
# 200 dresses and 178 coats refused 96 / 77 / 51 -> 59 / 54 / 22. The window centred on the whole
# view's parse instead of the photo's centre: 0.1034 / 0.0934.
WIDE_VIEW = 1.03
# A point within this many network-input pixels (a heatmap cell) of the photo's edge is out of
# frame (visibility 0): where a garment runs off the photo, the network puts the point it cannot
# see on the edge, and warped there the hem would pull the garment's panel over whatever the edge
# shows. On the first 150 real model photos (`make eval-real`'s VITON set, shipped network) the
# texels taken from skin, hair or background fall from 0.89 % to 0.79 % (2 px) and 0.73 % (5 px).
# A garment with most of its points on the edge fills the frame (a product shot cropped to it):
# its edges are its own, and its points stay.
FRAME_EDGE = 4.0
LETTERBOX_FILL = 255  # the bands of a photo of another aspect: white, as most shop backdrops


def type_probabilities(logits: np.ndarray, category: Category) -> dict[GarmentType, float]:
    """Softmax of ``logits (5,)`` within ``category``'s types."""
    z = logits[TYPE_LOGITS[category]].astype(np.float64)
    p = np.exp(z - z.max())
    p /= p.sum()
    return {g: float(q) for g, q in zip(CATEGORY_TYPES[category], p, strict=True)}


def presence(logits: np.ndarray, category: Category) -> float:
    """Probability (a sigmoid of ``logits (2,)``, categories in ``Category`` order) that the photo
    holds a supported garment of ``category``."""
    return float(1.0 / (1.0 + np.exp(-float(logits[list(Category).index(category)]))))


class Outputs(NamedTuple):
    """The network's outputs on one input, batch axis dropped."""

    heatmaps: np.ndarray  # (22, H/4, W/4)
    parse: np.ndarray  # (6, H/4, W/4) logits
    types: np.ndarray | None  # (5,) logits; None from a network without a type head
    present: np.ndarray | None  # (2,) logits; None from a network without a presence head


@dataclass(frozen=True)
class Letterbox:
    """Maps photo pixels to network-input pixels: ``input = photo * scale + offset``."""

    scale: float
    offset_x: float
    offset_y: float

    def to_photo(self, xy: np.ndarray) -> np.ndarray:
        return (xy - [self.offset_x, self.offset_y]) / self.scale

    def region(self, h: int, w: int) -> tuple[slice, slice]:
        """The network input's rows and columns that show a photo of ``h`` x ``w`` pixels."""
        x0, y0 = int(round(self.offset_x)), int(round(self.offset_y))
        return np.s_[y0 : y0 + int(round(h * self.scale)), x0 : x0 + int(round(w * self.scale))]


def letterbox(image: np.ndarray, size_hw: tuple[int, int], fill: int = LETTERBOX_FILL) -> tuple[np.ndarray, Letterbox]:
    """Resize ``image (h, w, 3)`` to fit ``size_hw`` keeping its aspect, padded with ``fill``."""
    h, w = image.shape[:2]
    H, W = size_hw
    scale = min(H / h, W / w)
    nh, nw = max(1, round(h * scale)), max(1, round(w * scale))
    resized = cv2.resize(image, (nw, nh), interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    out = np.full((H, W, 3), fill, np.uint8)
    oy, ox = (H - nh) // 2, (W - nw) // 2
    out[oy : oy + nh, ox : ox + nw] = resized
    return out, Letterbox(scale=nw / w, offset_x=float(ox), offset_y=float(oy))


def resized(image: np.ndarray, scale: float) -> np.ndarray:
    """``image (h, w, 3)`` scaled by ``scale`` on both axes; shrunk by area averaging, first by
    the whole factor in it (OpenCV's fast path, four times faster on a photo's 5.3) then by the rest."""
    if scale >= 1:
        return cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
    k = int(1 / scale)
    if k >= 2:
        image = cv2.resize(image, None, fx=1 / k, fy=1 / k, interpolation=cv2.INTER_AREA)
        scale *= k
    return cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)


def decode_heatmaps(
    heatmaps: np.ndarray, stride: float, beta: float = SOFT_ARGMAX_BETA
) -> tuple[np.ndarray, np.ndarray]:
    """Peak positions and values of heatmaps ``(k, h, w)``.

    The position is the soft-argmax the network is trained with (``softmax(beta * heatmap)``,
    then the expected cell) over the cells of at least ``PEAK_FLOOR`` of the map's maximum: on
    a clean peak it is the sub-pixel centre, and where the network is unsure (a hem centre on a
    plain straight hem) it spreads its mass and the expectation beats the argmax (validation NE
    0.0128 -> 0.0114 on T-shirts). Over the whole map, a low peak's thousands of cells near zero
    outweighed it and pulled the point to the middle of the map.
    Returns ``xy (k, 2)`` in input pixels (heatmap cell centres at ``(i + 0.5) * stride``)
    and ``peak (k,)``, the maximum of each map.
    """
    k, h, w = heatmaps.shape
    flat = heatmaps.reshape(k, -1).astype(np.float64)
    peak = flat.max(axis=1)
    p = np.exp(beta * (flat - peak[:, None]))
    p[flat < np.minimum(PEAK_FLOOR * peak, peak)[:, None]] = 0  # a map with no positive cell keeps its peak
    p = p.reshape(k, h, w)
    p /= p.sum(axis=(1, 2), keepdims=True)
    x = (p.sum(axis=1) * (np.arange(w) + 0.5)).sum(axis=-1)
    y = (p.sum(axis=2) * (np.arange(h) + 0.5)).sum(axis=-1)
    return np.column_stack([x, y]) * stride, peak.astype(heatmaps.dtype)


def in_frame(xy: np.ndarray, shape: tuple[int, int], margin: float) -> np.ndarray:
    """Which points ``xy (k, 2)`` lie inside a photo of ``shape`` (h, w), at least ``margin``
    pixels from its edges ``(k,) bool``."""
    h, w = shape
    x, y = xy[:, 0], xy[:, 1]
    return (x >= margin) & (x < w - margin) & (y >= margin) & (y < h - margin)


def framed(xy: np.ndarray, shape: tuple[int, int], margin: float, sure: np.ndarray) -> np.ndarray:
    """Which of a garment's points ``xy (k, 2)`` the photo of ``shape`` (h, w) shows ``(k,) bool``:
    the ``sure (k,) bool`` ones at least ``margin`` pixels inside its edges, or all the sure
    ones inside it where fewer than half of those are that far in (``FRAME_EDGE``)."""
    inside = sure & in_frame(xy, shape, 0.0)
    clear = sure & in_frame(xy, shape, margin)
    return clear if 2 * clear.sum() >= inside.sum() else inside


def flip_heatmaps(heatmaps: np.ndarray) -> np.ndarray:
    """Mirror heatmaps ``(22, h, w)`` left-right and swap left/right channels."""
    from api_schemas.garments import flip_permutation

    out = heatmaps[..., ::-1].copy()
    for g, sl in CHANNELS.items():
        out[sl] = out[sl][flip_permutation(g)]
    return out


@dataclass
class Prediction:
    landmarks: dict[GarmentType, np.ndarray]  # (l, 4): x, y, visibility 0/1/2, confidence
    segmentation: np.ndarray  # (h, w) uint8 class ids at the photo's resolution
    garments: list[GarmentType]  # one type per category found in the photo (by parse area)
    # How each type was chosen: "forced" (asked for), "network" (the type head's choice) or
    # "default" (the category's default type, with a network that has no type head).
    type_source: dict[GarmentType, str] = field(default_factory=dict)
    type_confidence: dict[GarmentType, float] = field(default_factory=dict)  # the network's, for that type
    warnings: list[str] = field(default_factory=list)  # a forced type contradicted, clothing skipped
    other_share: float = 0.0  # share of the photo (its window) parsed as other clothing (skirts, dresses, coats)
    heatmaps: np.ndarray | None = None  # (22, H/4, W/4) the network's, on the letterboxed ``window``
    # (x0, y0, x1, y1): the part of the photo the network saw (``WIDE_VIEW``), None for all of it
    window: tuple[int, int, int, int] | None = None

    def moved(self, window: tuple[int, int, int, int], shape: tuple[int, int]) -> "Prediction":
        """This prediction of the photo's ``window`` (x0, y0, x1, y1) in the photo's coordinates;
        ``shape`` (h, w): the photo's. The segmentation outside the window is background."""
        x0, y0, x1, y1 = window
        segmentation = np.zeros(shape, np.uint8)
        segmentation[y0:y1, x0:x1] = self.segmentation
        landmarks = {g: points + [x0, y0, 0, 0] for g, points in self.landmarks.items()}
        return replace(self, landmarks=landmarks, segmentation=segmentation, window=window)


@dataclass(frozen=True)
class _View:
    """The network's outputs on one photo (a whole photo or its window), before they are refined on it."""

    image: np.ndarray  # (h, w, 3) uint8
    boxed: np.ndarray  # (H, W, 3) uint8 the letterboxed network input
    box: Letterbox
    guide: np.ndarray  # (h', w', 3) uint8 the photo area-resized, for refine_labels
    heatmaps: np.ndarray  # (22, H/4, W/4)
    unbiased: np.ndarray  # (6, H/4, W/4) parse logits as the network gives them
    parse: np.ndarray  # (6, H/4, W/4) with the ``other`` bias and the parse's corrections
    labels: np.ndarray  # (H/4, W/4) uint8 its argmax
    type_logits: np.ndarray | None
    present: np.ndarray | None  # (2,) presence logits, CATEGORIES order

    @property
    def stride(self) -> float:
        """Input pixels per heatmap cell."""
        return self.boxed.shape[0] / self.heatmaps.shape[1]

    def sureness(self, categories: list[Category]) -> float:
        """How sure the network is of ``categories``' landmarks: the highest median heatmap peak of one."""
        return max(
            (
                float(np.median(np.clip(decode_heatmaps(self.heatmaps[CHANNELS[c]], self.stride)[1], 0, 1)))
                for c in categories
            ),
            default=0.0,
        )


def garment_found(
    category: Category, labels: np.ndarray, heatmaps: np.ndarray, min_area: float, min_confidence: float
) -> bool:
    """Whether ``auto`` finds a garment of ``category`` in the parse ``labels (h, w)`` and the
    ``heatmaps (22, h, w)``: at least ``min_area`` of the parse is of its class and the median
    peak of its landmark heatmaps is at least ``min_confidence`` (lower for a top alone in a
    product shot: ``PRODUCT_*``)."""
    channels = heatmaps[CHANNELS[category]]
    sure = float(np.median(channels.reshape(len(channels), -1).max(axis=1)))
    area = float((labels == CATEGORY_CLASS[category]).mean())
    if area >= min_area and sure >= min_confidence:
        return True
    person = float(np.isin(labels, (SegmentationClass.skin, SegmentationClass.hair)).mean())
    return category is Category.top and person < PRODUCT_PERSON and area >= PRODUCT_AREA and sure >= PRODUCT_CONFIDENCE


class LandmarkModel:
    """The ONNX landmark + parsing network with its pre- and post-processing."""

    def __init__(
        self,
        path,
        threads: int = 1,
        min_confidence: float = 0.2,
        min_area: float = 0.02,
        min_garment_confidence: float = MIN_GARMENT_CONFIDENCE,
        min_presence: dict[Category, float] = MIN_PRESENCE,
        flip_test: bool = True,
        type_head_categories: frozenset[Category] = TYPE_HEAD_CATEGORIES,
        sure_types: dict[Category, dict[GarmentType, float]] = SURE_TYPES,
        merge_pieces: bool = True,
        hem: bool = True,
        relabel: bool = True,
        other_bias: float = OTHER_BIAS,
        wide_view: bool = True,
    ) -> None:
        """``flip_test``: also run the mirrored photo and average (twice the time, lower error).
        ``merge_pieces``: same-fabric patches of ``other`` inside a garment go to it (``pieces``);
        ``hem``: the bottom's cells that are the top's hem by their colour go to the top (``hem``);
        ``relabel``: garment pixels that look like the wearer's skin or hair go to those (``lookalike``);
        ``other_bias``: subtracted from the ``other`` logit (``OTHER_BIAS``);
        ``wide_view``: a wide photo's centre window runs too, the surer view is kept (``WIDE_VIEW``).
        ``auto`` finds a garment where at least ``min_area`` of the photo is parsed as it and
        the median peak of its landmark heatmaps is at least ``min_garment_confidence`` (and the
        presence head, where the network has one, gives it ``min_presence``). The type
        head chooses the type of ``type_head_categories``, and elsewhere ``sure_types``' types
        where it is at least that sure of them; other garments get their category's default."""
        self.session = cpu_session(path, threads)
        shape = self.session.get_inputs()[0].shape
        self.input_hw = (int(shape[2]), int(shape[3]))
        self.min_confidence = min_confidence
        self.min_area = min_area
        self.min_garment_confidence = min_garment_confidence
        self.min_presence = min_presence
        self.flip_test = flip_test
        self.type_head_categories = type_head_categories
        self.sure_types = sure_types
        self.merge_pieces = merge_pieces
        self.hem = hem
        self.relabel = relabel
        self.other_bias = other_bias
        self.wide_view = wide_view

    def run(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, Letterbox]:
        """Raw outputs for an RGB photo: heatmaps ``(22, h, w)``, parse logits ``(6, h, w)``
        and type logits ``(5,)`` (None from a network without a type head)."""
        boxed, box = letterbox(image, self.input_hw)
        return (*self._infer(boxed)[:3], box)

    def _infer(self, boxed: np.ndarray) -> Outputs:
        """The network's outputs for a photo already letterboxed to the network's input."""
        x = (boxed.astype(np.float32) / 255.0).transpose(2, 0, 1)[None]
        name = self.session.get_inputs()[0].name
        names = [o.name for o in self.session.get_outputs()]

        def outputs(x: np.ndarray) -> dict[str, np.ndarray]:
            return {n: a[0] for n, a in zip(names, self.session.run(None, {name: x}), strict=True)}

        got = outputs(x)
        if self.flip_test:
            # The mirrored network input: its outputs mirror back onto the same cells exactly;
            # the type and presence logits are the mirror's too.
            flipped = outputs(np.ascontiguousarray(x[..., ::-1]))
            flipped["heatmaps"] = flip_heatmaps(flipped["heatmaps"])
            flipped["parse"] = flipped["parse"][..., ::-1]
            got = {n: (a + flipped[n]) / 2 for n, a in got.items()}
        return Outputs(got["heatmaps"], got["parse"], got.get("types"), got.get("present"))

    def predict(self, image: np.ndarray, garment: GarmentType | Category | str = "auto") -> Prediction:
        """Landmarks and segmentation of an RGB photo ``(h, w, 3) uint8``. ``garment``: ``auto``
        (every category found), a category (its type detected) or a type (forced). A wide photo
        may be seen through its centre window (``wide_view``, ``Prediction.window``); what
        ``auto`` finds is the whole photo's."""
        (H, W), (h, w) = self.input_hw, image.shape[:2]
        width = int(round(h * W / H))
        if not (self.wide_view and w > width * WIDE_VIEW):
            whole = self._look(image, *letterbox(image, self.input_hw))
            return self._finish(whole, garment, self._categories(whole, garment))
        # One resize to the network's height serves both views (cropped for the centre,
        # shrunk again for the whole) and the whole view's refining guide: the photo's own
        # resize is a third of the time on a square photo.
        tall = resized(image, H / h)
        boxed, box = letterbox(tall, self.input_hw)
        whole = self._look(image, boxed, replace(box, scale=box.scale * H / h), tall)
        categories = self._categories(whole, garment)
        if categories:
            x0 = (w - width) // 2
            left = int(round(x0 * H / h))
            seen = np.ascontiguousarray(tall[:, left : left + W])
            box = Letterbox(scale=H / h, offset_x=x0 * H / h - left, offset_y=0.0)
            centre = self._look(np.ascontiguousarray(image[:, x0 : x0 + width]), seen, box, seen)
            # Only the kept view is refined on the photo: the choice needs the heatmaps alone.
            if centre.sureness(categories) > whole.sureness(categories):
                return self._finish(centre, garment, categories).moved((x0, 0, x0 + width, h), (h, w))
        return self._finish(whole, garment, categories)

    def _look(self, image: np.ndarray, boxed: np.ndarray, box: Letterbox, guide: np.ndarray | None = None) -> "_View":
        """The network's outputs on ``image`` letterboxed as ``boxed`` (``box``), the ``other``
        bias and the parse's corrections on the input applied. ``guide``: the photo
        area-resized for refine_labels (the letterbox's photo pixels by default)."""
        if guide is None:
            guide = boxed[box.region(*image.shape[:2])]
        heatmaps, unbiased, type_logits, present = self._infer(boxed)
        raw = unbiased.copy()
        raw[SegmentationClass.other] -= self.other_bias
        parse = merge_pieces(boxed, raw) if self.merge_pieces else raw
        parse = reclaim_hem(boxed, parse) if self.hem else parse
        labels = parse.argmax(axis=0).astype(np.uint8)
        return _View(image, boxed, box, guide, heatmaps, unbiased, parse, labels, type_logits, present)

    def _categories(self, view: "_View", garment: GarmentType | Category | str) -> list[Category]:
        """The categories to digitize: those ``auto`` finds in ``view``, or the one asked for."""
        if garment == "auto":
            # The parse alone calls a plain backdrop a bottom (no training photo lacks a
            # garment); the garment's landmarks are unsure there (median peak 0.36, against
            # at least 0.50 on 300 validation photos), so they must agree.
            return [c for c in Category if self._found(c, view)]
        if garment in set(Category):
            return [Category(garment)]
        return [GarmentType(garment).category]

    def _finish(self, view: "_View", garment: GarmentType | Category | str, categories: list[Category]) -> Prediction:
        """The prediction of ``view``'s photo: the parse refined on it, types and landmarks of
        ``categories``."""
        image, box, type_logits = view.image, view.box, view.type_logits
        h, w = image.shape[:2]
        # Logits are upsampled before the class edges are refined on the photo (parse_refine).
        logits = cv2.resize(view.parse.transpose(1, 2, 0), self.input_hw[::-1], interpolation=cv2.INTER_LINEAR)
        segmentation = refine_labels(image, np.ascontiguousarray(logits[box.region(h, w)]), view.guide)
        if self.relabel:
            segmentation = relabel_lookalikes(image, segmentation)
        forced = None if garment == "auto" or garment in set(Category) else GarmentType(garment)
        landmarks, types, confidence, warnings = {}, {}, {}, []
        for c in categories:
            trusted = type_logits is not None and c in self.type_head_categories
            probs = type_probabilities(type_logits, c) if trusted and type_logits is not None else None
            best = max(probs, key=probs.__getitem__) if probs else None
            sure = self._sure_type(c, type_logits, segmentation)
            if forced:
                g, types[forced] = forced, "forced"
            elif best:
                g, types[best] = best, "network"
            elif sure:
                g, types[sure[0]] = sure[0], "network"
                confidence[g] = round(sure[1], 3)
            else:
                g, types[DEFAULT_TYPE[c]] = DEFAULT_TYPE[c], "default"
            if probs and best:
                confidence[g] = round(probs[g], 3)
                if best != g and probs[best] >= CONTRADICT_CONFIDENCE:
                    warnings.append(f"{g.value}: the photo looks like a {best.value} ({probs[best]:.2f})")
            xy, peak = decode_heatmaps(view.heatmaps[CHANNELS[c]], view.stride)
            photo = box.to_photo(xy)
            conf = np.clip(peak, 0.0, 1.0)
            on = framed(photo, (h, w), FRAME_EDGE / box.scale, conf >= self.min_confidence)
            vis = np.zeros(len(xy))
            under = segmentation[photo[on, 1].astype(int), photo[on, 0].astype(int)]
            vis[on] = np.where(under == CATEGORY_CLASS[c], 2, 1)
            landmarks[g] = np.column_stack([photo, vis, conf])
        # Patches merged into a garment that is not there stay other clothing, and the bias that
        # gives the garments their uncertain pixels does not count where there is none: a dress is
        # refused as unsupported, not as empty. So do the pixels of a garment the presence head
        # turned down (a dress's bodice parsed as a top).
        parsed = view.labels if landmarks else view.unbiased.argmax(axis=0)
        declined = [CATEGORY_CLASS[c] for c in self._declined(view, garment)]
        other = float(np.isin(parsed, [SegmentationClass.other, *declined]).mean())
        return Prediction(
            landmarks=landmarks,
            segmentation=segmentation,
            garments=list(landmarks),
            type_source=types,
            type_confidence=confidence,
            warnings=warnings,
            other_share=other,
            heatmaps=view.heatmaps,
        )

    def _sure_type(
        self, category: Category, type_logits: np.ndarray | None, segmentation: np.ndarray
    ) -> tuple[GarmentType, float] | None:
        """The most probable of ``sure_types``' types of ``category`` that reach their threshold
        (and show the skin of ``BARE_ARMS`` in ``segmentation (h, w)``), with its probability."""
        if type_logits is None or not self.sure_types.get(category):
            return None
        probs = type_probabilities(type_logits, category)
        sure = [t for t, at in self.sure_types[category].items() if probs[t] >= at]
        if any(t in BARE_ARMS for t in sure):
            area = max(int((segmentation == CATEGORY_CLASS[category]).sum()), 1)
            skin = int((segmentation == SegmentationClass.skin).sum()) / area
            sure = [t for t in sure if skin >= BARE_ARMS.get(t, 0.0)]
        best = max(sure, key=probs.__getitem__) if sure else None
        return (best, probs[best]) if best else None

    def _declined(self, view: "_View", garment: GarmentType | Category | str) -> list[Category]:
        """The categories that ``auto`` would have found in ``view`` but for the presence head."""
        if garment != "auto":
            return []
        return [c for c in Category if self._vetoed(c, view) and self._parsed(c, view)]

    def _found(self, category: Category, view: "_View") -> bool:
        return not self._vetoed(category, view) and self._parsed(category, view)

    def _vetoed(self, category: Category, view: "_View") -> bool:
        """Whether the presence head (a network that has one) says ``view`` has no ``category``."""
        return view.present is not None and presence(view.present, category) < self.min_presence[category]

    def _parsed(self, category: Category, view: "_View") -> bool:
        return garment_found(category, view.labels, view.heatmaps, self.min_area, self.min_garment_confidence)
