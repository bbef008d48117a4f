"""Garment templates: fixed-topology meshes whose UVs are their sewing-pattern panels.

Files (``models/templates/<garment>/``, written by ``services.factory.template``):
``template.json`` (landmarks, panels, seams, measurements, drape figures) and
``template.npz`` (arrays). Coordinates are glTF's (metres, Y up, facing +Z); UVs use the
glTF convention (origin at the atlas' top-left, v downwards), so ``uv * atlas_size`` is a
pixel position in the atlas PNG.
"""

import json
from dataclasses import dataclass
from pathlib import Path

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
        """Vertex id of every landmark, in the design's order, ``(l,) int``."""
        by_name = {lm["name"]: lm["vertex"] for lm in self.meta["landmarks"]}
        return np.array([by_name[n] for n in LANDMARK_NAMES[self.garment]])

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
        joints=arrays["joints"],
        weights=arrays["weights"],
        drapes=drapes,
    )
