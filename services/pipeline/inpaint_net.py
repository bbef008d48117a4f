"""The learned inpainting with the ONNX network, panel by panel.

Each panel's bounding box is prepared as in training (holes and everything outside the panel
filled from the panel's nearest known texel, then the two candidate fills and the hole mask:
``inpaint.network_input``). The network says per texel how to blend the candidates
(``alpha``, the weight of the copy); it runs at the working resolution it was trained
for (atlases larger than 512 at half size), while the candidates and the blend stay at full
resolution, so a copied pattern keeps its sharpness. Only the hole texels are written back.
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

    def weights(self, x: np.ndarray) -> np.ndarray:
        """``alpha (h, w)`` for a network input ``(h, w, 7)``."""
        h, w = x.shape[:2]
        padded = np.pad(x, ((0, -h % 8), (0, -w % 8), (0, 0)), mode="edge")  # the network halves the size 3 times
        alpha = self.session.run(None, {"input": np.ascontiguousarray(padded.transpose(2, 0, 1)[None])})[0]
        return alpha[0, 0, :h, :w]

    def fill(self, crop: np.ndarray, hole: np.ndarray, known: np.ndarray, factor: int = 1) -> np.ndarray:
        """Fill one nearest-filled crop ``(h, w, 3) uint8``; the network sees it shrunk by ``factor``."""
        x = network_input(crop, hole, known)
        h, w = hole.shape
        if factor == 1:
            alpha = self.weights(x)
        else:
            size = (max(1, w // factor), max(1, h // factor))
            small = np.dstack([cv2.resize(x[..., c : c + 3], size, interpolation=cv2.INTER_AREA) for c in (0, 3)]
                              + [cv2.resize(x[..., 6], size, interpolation=cv2.INTER_AREA) > 0])  # any hole: a hole
            small = small.astype(np.float32)
            alpha = cv2.resize(self.weights(small), (w, h), interpolation=cv2.INTER_LINEAR)
        out = alpha[..., None] * x[..., :3] + (1 - alpha[..., None]) * x[..., 3:6]
        return np.clip(out * 255.0 + 0.5, 0, 255).astype(np.uint8)

    def inpaint(self, atlas: np.ndarray, holes: np.ndarray, panel: np.ndarray) -> np.ndarray:
        """Fill ``holes (s, s) bool`` of ``atlas (s, s, 3) uint8``; other texels unchanged."""
        factor = max(1, atlas.shape[0] // WORK_ATLAS)
        return fill_panels(atlas, holes, panel, lambda crop, hole, known: self.fill(crop, hole, known, factor))
