"""Dense correspondence with the ONNX network: which point of the garment each photo pixel shows.

numpy/OpenCV only. The network (``services.factory.training.correspondence_net``) predicts, on
a grid of cells over the letterboxed photo, the position on the A-posed drape (X, Y metres on the
default avatar: the frame of every template's canonical view, ``views.CanonicalViews.metres_of``),
the scale of a Laplace distribution over it (its uncertainty) and whether the point faces the
front. The texture transfer adds the confident front-facing cells of the garment as TPS
correspondences beside the landmarks (``transfer.fit_warp``). Coordinates are photo pixels
(pixel centres at +0.5).
"""

from dataclasses import dataclass, replace

import numpy as np

from services.pipeline.landmarks import Letterbox, flip_heatmaps, letterbox
from services.pipeline.onnx_session import cpu_session
from services.pipeline.views import CanonicalViews

# The network's output units (shared with training): metres = CENTER + SCALE * output, about
# the avatar's centre line at its hips.
COORD_CENTER = (0.0, 0.9)
COORD_SCALE = 0.5


@dataclass(frozen=True)
class DenseField:
    """The network's prediction for one photo, on its cells.

    ``metres (gh, gw, 2)`` drape X, Y; ``scale (gh, gw)`` Laplace scale in metres; ``front
    (gh, gw)`` probability the point faces the front; ``photo_xy (gh, gw, 2)`` each cell's
    centre in photo pixels.
    """

    metres: np.ndarray
    scale: np.ndarray
    front: np.ndarray
    photo_xy: np.ndarray

    def points(
        self, views: CanonicalViews, mask: np.ndarray, max_scale: float, max_points: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Correspondences ``canonical (k, 2), photo (k, 2)`` of ``views``' garment and their
        scales ``(k,)`` (metres): the cells inside ``mask (h, w) bool`` (the garment's pixels)
        that face the front, are surer than ``max_scale`` metres and land on the garment's
        canonical silhouette; at most ``max_points``, spread evenly over the garment."""
        h, w = mask.shape
        xy = self.photo_xy.reshape(-1, 2)
        px = np.floor(xy).astype(int)
        inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
        keep = np.zeros(len(xy), bool)
        keep[inside] = mask[px[inside, 1], px[inside, 0]]
        keep &= (self.front.ravel() > 0.5) & (self.scale.ravel() <= max_scale)
        canonical = views.canonical_of(self.metres.reshape(-1, 2))
        c = np.floor(canonical).astype(int)
        ch, cw = views.silhouette.shape
        on = keep & (c[:, 0] >= 0) & (c[:, 0] < cw) & (c[:, 1] >= 0) & (c[:, 1] < ch)
        keep[on] = views.silhouette[c[on, 1], c[on, 0]] > 0
        keep &= on
        idx = np.flatnonzero(keep)
        if len(idx) > max_points:  # every k-th cell in raster order: the whole garment, thinned
            idx = idx[np.linspace(0, len(idx) - 1, max_points).round().astype(int)]
        return canonical[idx], xy[idx].astype(np.float64), self.scale.ravel()[idx]


class CorrespondenceModel:
    """The ONNX dense-correspondence network with its pre- and post-processing."""

    def __init__(self, path, threads: int = 1, flip_test: bool = False) -> None:
        """``flip_test``: also run the mirrored photo and average (twice the time)."""
        self.session = cpu_session(path, threads)
        shape = self.session.get_inputs()[0].shape
        self.input_hw = (int(shape[2]), int(shape[3]))
        self.flip_test = flip_test

    def predict(
        self, image: np.ndarray, heatmaps: np.ndarray, window: tuple[int, int, int, int] | None = None
    ) -> DenseField:
        """The dense field of an RGB photo ``(h, w, 3) uint8``, given the landmark network's
        heatmaps ``(22, H/4, W/4)`` on the same letterboxed input (``Prediction.heatmaps``), which is
        the photo's ``window`` (x0, y0, x1, y1; ``Prediction.window``) where one is given."""
        x0, y0, x1, y1 = window or (0, 0, image.shape[1], image.shape[0])
        image = image[y0:y1, x0:x1]
        boxed, box = letterbox(image, self.input_hw)
        x = (boxed.astype(np.float32) / 255.0).transpose(2, 0, 1)[None]
        heat = np.ascontiguousarray(heatmaps, np.float32)[None]
        out = self.session.run(None, {"image": x, "heatmaps": heat})[0][0].astype(np.float64)  # (4, gh, gw)
        if self.flip_test:
            mirrored_input = {"image": np.ascontiguousarray(x[..., ::-1]), "heatmaps": flip_heatmaps(heat[0])[None]}
            mirrored = self.session.run(None, mirrored_input)[0][0, :, :, ::-1].astype(np.float64)
            mirrored[0] = -mirrored[0]  # the templates are symmetric about X = 0
            out = (out + mirrored) / 2
        photo_box = replace(box, offset_x=box.offset_x - x0 * box.scale, offset_y=box.offset_y - y0 * box.scale)
        return field_of(out, photo_box, self.input_hw)


def field_of(out: np.ndarray, box: Letterbox, input_hw: tuple[int, int]) -> DenseField:
    """:class:`DenseField` of the network's raw output ``(4, gh, gw)`` on a letterboxed photo."""
    _, gh, gw = out.shape
    stride_y, stride_x = input_hw[0] / gh, input_hw[1] / gw
    gy, gx = np.mgrid[0:gh, 0:gw]
    cells = np.stack([(gx + 0.5) * stride_x, (gy + 0.5) * stride_y], -1)
    metres = np.stack([COORD_CENTER[0] + COORD_SCALE * out[0], COORD_CENTER[1] + COORD_SCALE * out[1]], -1)
    return DenseField(
        metres=metres,
        scale=COORD_SCALE * np.exp(np.clip(out[2], -8, 4)),
        front=1.0 / (1.0 + np.exp(-out[3])),
        photo_xy=box.to_photo(cells),
    )
