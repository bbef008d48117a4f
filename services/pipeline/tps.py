"""Thin-Plate-Spline warps, in numpy, and their dense evaluation for ``cv2.remap``.

A spline maps 2D points ``p`` (the source plane) to ``f(p)`` (the target plane):
``f(p) = a0 + A p + sum_i w_i U(|p - c_i|)`` with ``U(r) = r^2 log r^2`` and control points
``c_i``. With ``regularization = 0`` it interpolates the controls exactly; a positive value
trades exactness for smoothness (the thin-plate bending energy), in the units of ``U``
evaluated on the source coordinates (pixels here).

For backward warping the source is the output image (the atlas or a canonical view) and the
target is the photo, so the dense map says where each output pixel samples the photo.
"""

import cv2
import numpy as np


def _kernel(d2: np.ndarray) -> np.ndarray:
    """``U`` from squared distances, with ``U(0) = 0``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(d2 > 0, d2 * np.log(np.maximum(d2, 1e-300)), 0.0)


def _squared_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(n, m)`` squared distances between ``a (n, 2)`` and ``b (m, 2)``, by one matrix product
    (a broadcast difference is several times slower with hundreds of controls)."""
    d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None] - 2.0 * (a @ b.T)
    return np.maximum(d2, 0.0)


class ThinPlateSpline:
    """A TPS fitted to ``source (n, 2) -> target (n, 2)`` float correspondences, n >= 3."""

    def __init__(self, source: np.ndarray, target: np.ndarray, regularization: float | np.ndarray = 0.0) -> None:
        """``regularization``: one value, or one per control ``(n,)`` (a looser fit to the
        less certain ones)."""
        source = np.asarray(source, np.float64)
        target = np.asarray(target, np.float64)
        if source.ndim != 2 or source.shape[1] != 2 or source.shape != target.shape:
            raise ValueError(f"source {source.shape} and target {target.shape} must both be (n, 2)")
        if len(source) < 3:
            raise ValueError(f"a TPS needs at least 3 control points, got {len(source)}")
        n = len(source)
        regularization = np.broadcast_to(np.asarray(regularization, np.float64), (n,))
        if (regularization < 0).any():
            raise ValueError(f"regularization must be >= 0, got {regularization.min()}")
        # Centre and scale the source for conditioning; the kernel is evaluated in pixels.
        self.center = source.mean(axis=0)
        self.scale = float(np.abs(source - self.center).max()) or 1.0
        k = _kernel(_squared_distances(source, source)) + np.diag(regularization)
        p = np.hstack([np.ones((n, 1)), (source - self.center) / self.scale])
        system = np.zeros((n + 3, n + 3))
        system[:n, :n], system[:n, n:], system[n:, :n] = k, p, p.T
        rhs = np.zeros((n + 3, 2))
        rhs[:n] = target
        try:
            solution = np.linalg.solve(system, rhs)
        except np.linalg.LinAlgError:
            # Collinear or repeated controls: the least-squares solution is still a usable warp.
            solution = np.linalg.lstsq(system, rhs, rcond=None)[0]
        self.controls = source
        self.weights = solution[:n]  # (n, 2)
        self.affine = solution[n:]  # (3, 2)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Map ``points (..., 2)`` to the target plane ``(..., 2)`` float64."""
        points = np.asarray(points, np.float64)
        flat = points.reshape(-1, 2)
        out = np.empty_like(flat)
        for start in range(0, len(flat), 65536):  # bounded memory: chunk x n distances
            chunk = flat[start : start + 65536]
            u = _kernel(_squared_distances(chunk, self.controls))
            out[start : start + 65536] = (
                self.affine[0] + ((chunk - self.center) / self.scale) @ self.affine[1:] + u @ self.weights
            )
        return out.reshape(points.shape)

    def dense_map(self, shape: tuple[int, int], step: int = 8) -> tuple[np.ndarray, np.ndarray]:
        """``map_x, map_y (h, w) float32`` of every pixel centre of a ``shape`` grid.

        Pixel ``(x, y)`` is the point ``(x + 0.5, y + 0.5)``; targets use the same
        convention, so subtract 0.5 before ``cv2.remap``. The spline is evaluated exactly
        on a grid every ``step`` pixels and bilinearly interpolated in between.
        """
        h, w = shape
        # Nodes sit where cv2.resize puts source pixels when upscaling by ``step``, with one
        # node beyond each border so that every pixel lies between nodes.
        gy = (np.arange(-(-h // step) + 2) - 1) * step + (step - 1) / 2 + 0.5
        gx = (np.arange(-(-w // step) + 2) - 1) * step + (step - 1) / 2 + 0.5
        coarse = self(np.stack(np.meshgrid(gx, gy), -1)).astype(np.float32)  # (gh, gw, 2)
        dense = cv2.resize(coarse, (len(gx) * step, len(gy) * step), interpolation=cv2.INTER_LINEAR)
        dense = dense[step : step + h, step : step + w]
        return np.ascontiguousarray(dense[..., 0]), np.ascontiguousarray(dense[..., 1])
