"""The single entry point: a photo (and optionally a back view) -> UV atlas, GLB garments.

Stages: landmarks and segmentation (ONNX) -> TPS transfer into the atlas -> inpainting of
the holes -> bleeding past the panels -> GLB export. ``Digitizer`` holds the models (load
once per worker process); ``digitize`` uses a process-wide default one.
"""

import hashlib
import json
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache, partial
from pathlib import Path
from typing import cast

import numpy as np

from api_schemas.garments import LANDMARK_NAMES, Category, GarmentType
from services.pipeline import atlas as codes
from services.pipeline.avatar import Avatar, load_avatar
from services.pipeline.export import garment_glb, outfit_glb
from services.pipeline.imageio import encode_png
from services.pipeline.inpaint import CLASSICAL, ClassicalMethod, inpaint_classical
from services.pipeline.landmarks import LandmarkModel, Prediction
from services.pipeline.overlay import draw_overlay
from services.pipeline.template import TEMPLATE_DIR, GarmentTemplate, load_template
from services.pipeline.transfer import SideWarp, TransferError, TransferOptions, transfer
from services.pipeline.views import canonical_views

MODELS = Path(__file__).resolve().parents[2] / "models"
INPAINT_METHODS = ("auto", "network", *CLASSICAL)
# What ``auto`` runs per category: ``ring`` (the network's candidates, chosen per panel by their
# ring scores) or the network. On generator version 4's texture photos (60, hole PSNR) the
# network no longer earns its time: tops 45.08 vs 45.07 dB at a 512 atlas and 43.43 vs 43.50 dB
# at 1024, bottoms 1.2 and 0.4 dB behind, for 2.2 times the time. It was trained on a world of
# T-shirts and trousers; ``--inpaint network`` runs it.
AUTO_INPAINT: dict[Category, str] = {Category.top: "ring", Category.bottom: "ring"}


# The share of a photo parsed as other clothing over which a photo without a top or bottom is
# refused as unsupported (a dress, a skirt, a coat over everything) rather than as empty, and a
# digitized photo says that clothing was skipped. Shoes and a belt stay below it.
OTHER_SHARE = 0.04


def file_version(path: Path) -> str:
    """A file's version as results name it: the start of its SHA-256 (models and templates
    are rebuilt by make targets, not numbered)."""
    return "sha256:" + hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12]


class DigitizeError(ValueError):
    """The photo cannot be digitized; the message says why (shown to the client) and ``code``
    names the failure for machines (``no-garment``, ``unsupported-garment``, ...)."""

    def __init__(self, message: str, code: str = "digitize-failed") -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class DigitizeOptions:
    transfer: TransferOptions = field(default_factory=TransferOptions)
    inpaint: str = "auto"  # one of INPAINT_METHODS
    atlas_size: int = 1024
    body: str = "default"  # avatar body preset of the outfit


@dataclass
class GarmentResult:
    garment: GarmentType
    atlas: np.ndarray  # (s, s, 3) uint8, complete and bled past the panels
    raw_atlas: np.ndarray  # (s, s, 3) uint8, the transfer before inpainting (holes black)
    source: np.ndarray  # (s, s) uint8 codes of ``services.pipeline.atlas``
    landmarks: np.ndarray  # (l, 4) x, y, visibility, confidence in photo pixels
    glb: bytes
    quality: dict[str, float]
    warp: SideWarp  # the front photo's warp (canonical view -> photo) the atlas came through
    warnings: list[str] = field(default_factory=list)  # what the client should know (a back photo not used)


@dataclass
class Digitization:
    garments: dict[GarmentType, GarmentResult]
    segmentation: np.ndarray  # (h, w) uint8 class ids at the photo's resolution
    overlay: np.ndarray  # (h, w, 3) uint8
    outfit_glb: bytes
    timings_ms: dict[str, float]
    inpainting: dict[GarmentType, str]  # the hole fill that ran on each garment (``auto`` resolved)
    type_source: dict[GarmentType, str] = field(default_factory=dict)  # as in ``Prediction``
    type_confidence: dict[GarmentType, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)  # the photo's, besides each garment's
    versions: dict[str, object] = field(default_factory=dict)  # of the models and templates that made it

    def landmarks_json(self) -> dict:
        """``{garment: {names, points}}``, points ``[x, y, visibility, confidence]``."""
        return {
            g.value: {"names": list(LANDMARK_NAMES[g]), "points": np.round(r.landmarks, 3).tolist()}
            for g, r in self.garments.items()
        }

    def result_json(self) -> dict:
        return {
            "garments": [g.value for g in self.garments],
            "types": {
                g.value: {
                    "category": g.category.value,
                    "type_source": self.type_source.get(g, "given"),
                    "confidence": self.type_confidence.get(g),
                }
                for g in self.garments
            },
            "inpainting": {g.value: m for g, m in self.inpainting.items()},
            "timings_ms": self.timings_ms,
            "quality": {g.value: r.quality for g, r in self.garments.items()},
            "warnings": self.warnings + [f"{g.value}: {w}" for g, r in self.garments.items() for w in r.warnings],
            "versions": self.versions,
        }

    def artifacts(self) -> dict[str, bytes]:
        """File name -> bytes. The first garment also gets the plain names (``atlas.png``,
        ``garment.glb``, ``source.png``); every garment gets ``<garment>_...`` names."""
        out: dict[str, bytes] = {}
        for k, (g, r) in enumerate(self.garments.items()):
            files = {
                "atlas.png": encode_png(r.atlas),
                "garment.glb": r.glb,
                "source.png": encode_png(r.source),
                "atlas_raw.png": encode_png(r.raw_atlas),
            }
            for name, data in files.items():
                out[f"{g.value}_{name}"] = data
                if k == 0:
                    out[name] = data
        out["outfit.glb"] = self.outfit_glb
        out["landmarks.json"] = json.dumps(self.landmarks_json(), indent=1).encode()
        out["segmentation.png"] = encode_png(self.segmentation)
        out["overlay.png"] = encode_png(self.overlay)
        out["result.json"] = json.dumps(self.result_json(), indent=1).encode()
        return out

    def write(self, directory: Path) -> list[Path]:
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        paths = []
        for name, data in self.artifacts().items():
            (directory / name).write_bytes(data)
            paths.append(directory / name)
        return paths


def quality(source: np.ndarray, landmarks: np.ndarray) -> dict[str, float]:
    """Fractions of the panel texels by source, and the landmark confidence."""
    panel = source != codes.OUTSIDE
    total = max(int(panel.sum()), 1)
    frac = {
        name: round(float((source == code).sum()) / total, 4)
        for code, name in codes.SOURCE_NAMES.items()
        if code not in (codes.OUTSIDE, codes.HOLE)
    }
    conf = landmarks[:, 3]
    return {"texture_" + k: v for k, v in frac.items()} | {
        "landmark_confidence_mean": round(float(conf.mean()), 4),
        "landmark_confidence_min": round(float(conf.min()), 4),
        "landmarks_visible": int((landmarks[:, 2] == 2).sum()),
    }


class Digitizer:
    """Models and templates, loaded once; ``digitize`` is safe to call repeatedly."""

    def __init__(
        self,
        landmark_model: Path | str | None = MODELS / "landmarks.onnx",
        threads: int = 1,
        inpaint_model: Path | str | None = MODELS / "inpaint.onnx",
        correspondence_model: Path | str | None = MODELS / "correspondence.onnx",
    ) -> None:
        """``landmark_model`` None: no network, only :meth:`from_prediction` works.
        ``inpaint_model`` None or missing: classical inpainting only.
        ``correspondence_model`` None or missing: the warp from the landmarks and outline only."""
        self.threads = threads
        self.landmarks = None
        if landmark_model is not None:
            path = Path(landmark_model)
            if not path.exists():
                raise FileNotFoundError(f"landmark model {path} is missing; run `make train-landmarks`")
            self.landmarks = LandmarkModel(path, threads=threads)
        self.inpainter = None
        if inpaint_model is not None and Path(inpaint_model).exists():
            from services.pipeline.inpaint_net import InpaintModel

            self.inpainter = InpaintModel(inpaint_model, threads=threads)
        self.correspondence = None
        if correspondence_model is not None and Path(correspondence_model).exists():
            from services.pipeline.correspondence import CorrespondenceModel

            self.correspondence = CorrespondenceModel(correspondence_model, threads=threads)
        self.avatar: Avatar = load_avatar()
        self.templates: dict[GarmentType, GarmentTemplate] = {g: load_template(g) for g in GarmentType}
        self.model_versions = {
            "landmarks": file_version(Path(landmark_model)) if landmark_model is not None else None,
            "inpaint": file_version(Path(inpaint_model)) if self.inpainter is not None and inpaint_model else None,
            "correspondence": (
                file_version(Path(correspondence_model))
                if self.correspondence is not None and correspondence_model
                else None
            ),
        }
        self.template_versions = {g: file_version(TEMPLATE_DIR / g.value / "template.npz") for g in GarmentType}

    def predict(
        self, image: np.ndarray, garment: GarmentType | Category | str = "auto", back_image: np.ndarray | None = None
    ) -> tuple[Prediction, tuple[np.ndarray, Prediction] | None]:
        """Landmarks and segmentation of the photo, and of the back photo flipped left-right
        (so that it reads like a front view) with its prediction. Raises ``DigitizeError``
        when no garment is found."""
        if self.landmarks is None:
            raise DigitizeError("this digitizer has no landmark model", code="model-missing")
        prediction = self.without_absent(self.landmarks.predict(image, garment))
        if not prediction.garments and prediction.other_share >= OTHER_SHARE:
            raise DigitizeError(
                "the photo shows only clothing this service does not digitize (a dress, skirt, coat or "
                f"other garment: {prediction.other_share:.0%} of the photo); supported: tops and bottoms",
                code="unsupported-garment",
            )
        if not prediction.garments:
            raise DigitizeError("no top or bottom found in the photo", code="no-garment")
        if prediction.other_share >= OTHER_SHARE:
            prediction.warnings.append(
                f"other clothing skipped (a skirt, dress, jacket or other garment: {prediction.other_share:.0%} "
                "of the photo)"
            )
        back = None
        if back_image is not None:
            flipped = np.ascontiguousarray(back_image[:, ::-1])
            hint = prediction.garments[0] if len(prediction.garments) == 1 else "auto"
            back = (flipped, self.without_absent(self.landmarks.predict(flipped, hint)))
        return prediction, back

    def without_absent(self, prediction: Prediction) -> Prediction:
        """The prediction with the landmarks each type lacks (a tank top's cuffs) marked not
        present: visibility and confidence 0 (the network predicts every landmark of a category)."""
        for g, points in prediction.landmarks.items():
            points[~self.templates[g].landmark_present, 2:] = 0
        return prediction

    def digitize(
        self,
        image: np.ndarray,
        garment: GarmentType | str = "auto",
        back_image: np.ndarray | None = None,
        options: DigitizeOptions = DigitizeOptions(),
    ) -> Digitization:
        """Digitize an RGB photo ``(h, w, 3) uint8``; ``garment`` may be ``auto``."""
        t0 = time.perf_counter()
        prediction, back = self.predict(image, garment, back_image)
        timings = {"landmarks": (time.perf_counter() - t0) * 1e3}
        return self.from_prediction(image, prediction, back, options, timings)

    def from_prediction(
        self,
        image: np.ndarray,
        prediction: Prediction,
        back: tuple[np.ndarray, Prediction] | None = None,
        options: DigitizeOptions = DigitizeOptions(),
        timings: dict | None = None,
    ) -> Digitization:
        """The stages after the landmarks, for a given prediction (also used with the
        ground-truth landmarks of synthetic samples). The dense correspondence joins the front's
        warp where there is a network, the options ask for it and the prediction has the landmark
        network's heatmaps that guide it (ground truth has none)."""
        timings = dict(timings or {})
        dense = None
        if self.correspondence is not None and options.transfer.dense and prediction.heatmaps is not None:
            t = time.perf_counter()
            dense = self.correspondence.predict(image, prediction.heatmaps, prediction.window)
            timings["correspondence"] = (time.perf_counter() - t) * 1e3
        method = options.inpaint
        if method not in INPAINT_METHODS:
            raise DigitizeError(f"unknown inpainting method {method!r}; choose from {INPAINT_METHODS}")
        fills = {g: self._hole_fill(self._resolve(method, g)) for g in prediction.garments}
        if options.body not in self.avatar.bodies:
            raise DigitizeError(f"no avatar body {options.body!r}; choose from {sorted(self.avatar.bodies)}")
        parts: dict[GarmentType, dict] = {}  # each garment's result but its GLB
        for stage in ("transfer", "inpaint", "export"):
            timings.setdefault(stage, 0.0)
        for g in prediction.garments:
            views = canonical_views(g, options.atlas_size)
            lm = prediction.landmarks[g]
            t = time.perf_counter()
            back_args = {}
            if back is not None and g in back[1].landmarks:
                back_args = {
                    "back_photo": back[0],
                    "back_landmarks": back[1].landmarks[g],
                    "back_segmentation": back[1].segmentation,
                }
            try:
                moved = transfer(
                    views, image, lm, prediction.segmentation, options=options.transfer, dense=dense, **back_args
                )
            except TransferError as exc:  # the photo's fault; any other error is a bug and propagates
                raise DigitizeError(f"{g.value}: {exc}") from exc
            timings["transfer"] += (time.perf_counter() - t) * 1e3
            t = time.perf_counter()
            holes = moved.source == codes.HOLE
            filled = fills[g][1](moved.atlas, holes, views.panel)
            source = np.where(holes, codes.INPAINTED, moved.source).astype(np.uint8)
            filled = codes.bleed(filled, bleed_cache(g, options.atlas_size))
            timings["inpaint"] += (time.perf_counter() - t) * 1e3
            parts[g] = {
                "garment": g,
                "atlas": filled,
                "raw_atlas": moved.atlas,
                "source": source,
                "landmarks": lm,
                "quality": quality(source, lm),
                "warnings": [moved.back_error] if moved.back_error else [],
                "warp": moved.front,
            }
        t = time.perf_counter()
        with ThreadPoolExecutor(1) as pool:
            # the garments' GLBs and the overlay on a second thread while the outfit is built:
            # JPEG encoding, OpenCV and numpy release the GIL
            glbs = {g: pool.submit(garment_glb, self.templates[g], p["atlas"], self.avatar) for g, p in parts.items()}
            overlay_job = pool.submit(
                draw_overlay, image, prediction.segmentation, {g: p["landmarks"] for g, p in parts.items()}
            )
            outfit = outfit_glb(
                self.avatar, {g: (self.templates[g], p["atlas"]) for g, p in parts.items()}, options.body
            )
            results = {g: GarmentResult(**p, glb=glbs[g].result()) for g, p in parts.items()}
            overlay = overlay_job.result()
        timings["export"] += (time.perf_counter() - t) * 1e3
        timings = {k: round(v, 1) for k, v in timings.items()}
        timings["total"] = round(sum(timings.values()), 1)
        return Digitization(
            garments=results,
            segmentation=prediction.segmentation,
            overlay=overlay,
            outfit_glb=outfit,
            timings_ms=timings,
            inpainting={g: name for g, (name, _) in fills.items()},
            type_source=dict(prediction.type_source),
            type_confidence=dict(prediction.type_confidence),
            warnings=list(prediction.warnings),
            versions={
                **self.model_versions,
                "templates": {g.value: self.template_versions[g] for g in results},
            },
        )

    def _resolve(self, method: str, garment: GarmentType) -> str:
        """The inpainting method that ``method`` means for ``garment`` (``auto`` resolved)."""
        if method != "auto":
            return method
        auto = AUTO_INPAINT[garment.category]
        return auto if auto != "network" or self.inpainter is not None else "ring"

    def _hole_fill(self, method: str) -> tuple[str, Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]]:
        """The method and its ``fill(atlas, holes, panel)`` (``auto`` already resolved)."""
        if method != "network":
            return method, partial(inpaint_classical, method=cast(ClassicalMethod, method), threads=self.threads)
        if self.inpainter is None:
            raise DigitizeError("inpainting method 'network' needs models/inpaint.onnx; run `make train-inpaint`")
        return method, self.inpainter.inpaint


@lru_cache(maxsize=4)
def bleed_cache(garment: GarmentType, size: int) -> np.ndarray:
    return codes.bleed_index(canonical_views(garment, size).panel)


@lru_cache(maxsize=1)
def default_digitizer() -> Digitizer:
    return Digitizer()


def digitize(
    image: np.ndarray,
    garment: GarmentType | str = "auto",
    back_image: np.ndarray | None = None,
    options: DigitizeOptions = DigitizeOptions(),
) -> Digitization:
    """Digitize a photo with the shipped models (loaded on first use)."""
    return default_digitizer().digitize(image, garment, back_image, options)
