"""The learned inpainting with the ONNX network, panel by panel.

Each panel's bounding box is prepared as in training (holes and everything outside the panel
filled from the panel's nearest known texel, the holes then by Navier-Stokes, plus the hole
mask: ``inpaint.network_input``), run through the network at
the working resolution it was trained for (atlases larger than 512 are processed at half
size, the fill upsampled), and only the hole texels are written back.
"""

from pathlib import Path

import cv2
import numpy as np

from services.pipeline.inpaint import fill_panels, network_input

WORK_ATLAS = 512  # the atlas resolution the network was trained at


class InpaintModel:
    def __init__(self, path: Path | str, threads: int = 1) -> None:
        import onnxruntime as ort  # the gateway never imports this module

        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])

    def run(self, rgb: np.ndarray, hole: np.ndarray) -> np.ndarray:
        """The network on one nearest-filled crop ``(h, w, 3) uint8`` -> ``(h, w, 3) uint8``."""
        h, w = hole.shape
        ph, pw = -h % 8, -w % 8  # the network halves the size three times
        x = network_input(rgb, hole)
        x = np.pad(x, ((0, ph), (0, pw), (0, 0)), mode="edge").transpose(2, 0, 1)[None]
        out = self.session.run(None, {"input": np.ascontiguousarray(x)})[0][0, :, :h, :w]
        return np.clip(out.transpose(1, 2, 0) * 255.0 + 0.5, 0, 255).astype(np.uint8)

    def inpaint(self, atlas: np.ndarray, holes: np.ndarray, panel: np.ndarray) -> np.ndarray:
        """Fill ``holes (s, s) bool`` of ``atlas (s, s, 3) uint8``; other texels unchanged."""
        factor = max(1, atlas.shape[0] // WORK_ATLAS)

        def fill(crop: np.ndarray, hole: np.ndarray, known: np.ndarray) -> np.ndarray:
            if factor == 1:
                return self.run(crop, hole)
            h, w = hole.shape
            small = cv2.resize(crop, (w // factor, h // factor), interpolation=cv2.INTER_AREA)
            small_hole = cv2.resize(hole.astype(np.uint8), (w // factor, h // factor), interpolation=cv2.INTER_AREA) > 0
            return cv2.resize(self.run(small, small_hole), (w, h), interpolation=cv2.INTER_LINEAR)

        return fill_panels(atlas, holes, panel, fill)
