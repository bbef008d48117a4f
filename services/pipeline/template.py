"""Garment templates: fixed-topology meshes whose UVs are their sewing-pattern panels.

Files (``models/templates/<garment>/``, written by ``services.factory.garments.template``):
``template.json`` (landmarks, panels, seams, measurements, drape figures) and
``template.npz`` (arrays). Coordinates are glTF's (metres, Y up, facing +Z); UVs use the
glTF convention (origin at the atlas' top-left, v downwards), so ``uv * atlas_size`` is a
pixel position in the atlas PNG.
"""

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from api_schemas.garments import LANDMARK_NAMES, GarmentType

TEMPLATE_DIR = Path(__file__).resolve().parents[2] / "models" / "templates"


@dataclass(frozen=True)
class GarmentTemplate:
    garment: GarmentType
    meta: dict
    vertices: np.ndarray  # (n, 3) float32, draped on the default avatar in its A-pose
    vertices_tpose: np.ndarray  # (n, 3) float32
    faces: np.ndarray  # (m, 3) int32
    uv: np.ndarray  # (n, 2) float32
    pattern: np.ndarray  # (n, 2) float32, flat panel coordinates in metres
    face_panel: np.ndarray  # (m,) uint8, index into ``panel_names``
    vertex_panel: np.ndarray  # (n,) uint8
    seam_pairs: np.ndarray  # (k, 2) int32
    mirror: np.ndarray  # (n,) int32, the vertex a left-right flip maps each vertex to
    joints: np.ndarray  # (n, 4) uint16, avatar bone ids
    weights: np.ndarray  # (n, 4) float32
    drapes: dict[str, np.ndarray]  # body preset -> (n, 3) float32

    @property
    def panel_names(self) -> list[str]:
        return list(self.meta["panel_order"])

    @property
    def atlas_size(self) -> int:
        return int(self.meta["atlas_size"])

    @property
    def landmark_vertices(self) -> np.ndarray:
        """Vertex id of every landmark, in the category's order, ``(l,) int``; -1 where the
        type has no such landmark (``"absent": true`` in ``template.json``: a tank top's cuffs)."""
        by_name = {lm["name"]: lm.get("vertex", -1) for lm in self.meta["landmarks"]}
        return np.array([by_name[n] for n in LANDMARK_NAMES[self.garment]])

    @property
    def landmark_present(self) -> np.ndarray:
        """Which of the category's landmarks the type has ``(l,) bool``."""
        return self.landmark_vertices >= 0

    def panel_masks(self, size: int | None = None) -> np.ndarray:
        """Panel index of every atlas texel ``(size, size) int16``, -1 between panels."""
        size = size or self.atlas_size
        out = np.full((size, size), -1, np.int16)
        for i, panel in enumerate(self.meta["panels"]):
            polygon = np.round(np.asarray(panel["uv_polygon"]) * size - 0.5).astype(np.int32)
            cv2.fillPoly(out, [polygon], i)
        return out

    def texel_pattern(self, size: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pattern position in metres of every atlas texel centre, and its panel.

        Returns ``x, y (size, size) float32`` and ``panel (size, size) int16`` (-1 outside).
        Within a panel the UV layout is a scale and a shift of the pattern, fitted here.
        """
        size = size or self.atlas_size
        panel = self.panel_masks(size)
        v, u = (np.mgrid[0:size, 0:size] + 0.5) / size
        x = np.zeros((size, size), np.float32)
        y = np.zeros((size, size), np.float32)
        for i in range(len(self.panel_names)):
            sel = self.vertex_panel == i
            design = np.hstack([self.uv[sel], np.ones((sel.sum(), 1))])
            coef, *_ = np.linalg.lstsq(design, self.pattern[sel], rcond=None)  # (3, 2)
            inside = panel == i
            x[inside] = u[inside] * coef[0, 0] + v[inside] * coef[1, 0] + coef[2, 0]
            y[inside] = u[inside] * coef[0, 1] + v[inside] * coef[1, 1] + coef[2, 1]
        return x, y, panel

    def draped(self, body: str = "default") -> np.ndarray:
        """Draped vertices ``(n, 3)`` on a body preset of the avatar."""
        if body == "default":
            return self.vertices
        if body not in self.drapes:
            raise KeyError(f"no drape for body {body!r}; have {sorted(self.drapes)}")
        return self.drapes[body]


def load_template(garment: GarmentType | str, directory: Path = TEMPLATE_DIR) -> GarmentTemplate:
    garment = GarmentType(garment)
    folder = directory / garment.value
    meta = json.loads((folder / "template.json").read_text())
    with np.load(folder / "template.npz") as a:
        arrays = {k: a[k] for k in a.files}
    drapes = {k.split(".", 1)[1]: v for k, v in arrays.items() if k.startswith("drape.")}
    return GarmentTemplate(
        garment=garment,
        meta=meta,
        vertices=arrays["vertices"],
        vertices_tpose=arrays["vertices_tpose"],
        faces=arrays["faces"],
        uv=arrays["uv"],
        pattern=arrays["pattern"],
        face_panel=arrays["face_panel"],
        vertex_panel=arrays["vertex_panel"],
        seam_pairs=arrays["seam_pairs"],
        mirror=arrays["mirror"],
        joints=arrays["joints"],
        weights=arrays["weights"],
        drapes=drapes,
    )
