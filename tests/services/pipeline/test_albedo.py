"""Shading removal on drawn atlases: smooth light goes, stripes and colour blocks stay."""

import numpy as np

from services.pipeline.albedo import _poisson, remove_shading, shading_ratio

SIZE = 256


def fabric() -> np.ndarray:
    """Red and cream stripes over a dark-green lower block, ``(SIZE, SIZE, 3)`` linear."""
    out = np.zeros((SIZE, SIZE, 3))
    out[:] = (0.6, 0.08, 0.06)
    out[:, (np.arange(SIZE) // 16) % 2 == 1] = (0.8, 0.75, 0.6)
    out[170:] = (0.03, 0.2, 0.06)
    return out


def srgb(linear: np.ndarray) -> np.ndarray:
    return np.round(np.clip(linear, 0, 1) ** (1 / 2.2) * 255).astype(np.uint8)


def linear(image: np.ndarray) -> np.ndarray:
    return (image.astype(np.float64) / 255.0) ** 2.2


def light_spread(image: np.ndarray, truth: np.ndarray, where: np.ndarray) -> float:
    """How much the light varies over ``where``: the spread of the log luminance ratio to the truth."""
    luma = (0.2126, 0.7152, 0.0722)
    return float(np.std(np.log((linear(image)[where] @ luma) / (truth[where] @ luma))))


def test_poisson_integrates_differences_back():
    field = np.random.default_rng(0).normal(size=(30, 40)).cumsum(0).cumsum(1)
    gx, gy = np.zeros_like(field), np.zeros_like(field)
    gx[:, :-1], gy[:-1] = np.diff(field, axis=1), np.diff(field, axis=0)
    assert np.allclose(_poisson(gx, gy), field - field.mean())


def test_smooth_shading_goes_and_the_fabric_stays():
    truth = fabric()
    yy, xx = np.mgrid[:SIZE, :SIZE] / SIZE
    light = 0.35 + 0.65 * np.exp(-((xx - 0.8) ** 2 + (yy - 0.2) ** 2) / 0.3)  # a soft key light from the top right
    photo = srgb(truth * light[..., None])
    panel = np.zeros((SIZE, SIZE), np.int16)
    known = np.ones((SIZE, SIZE), bool)
    known[100:130, 20:60] = False  # a hole: left as it is
    out = remove_shading(photo, known, panel)
    assert (out[~known] == photo[~known]).all()
    # Up to one brightness for the panel, the result is the fabric: the light's spread is gone.
    assert light_spread(out, truth, known) < 0.4 * light_spread(photo, truth, known)
    stripes = linear(out)[20:60, 100:200].mean(axis=0)  # the stripes' contrast stays
    assert stripes.max() / max(stripes.min(), 1e-3) > 3


def test_no_known_texels_no_change():
    photo = srgb(fabric())
    empty = np.zeros((SIZE, SIZE), bool)
    assert (shading_ratio(photo, empty, np.zeros((SIZE, SIZE), np.int16)) == 1).all()
    assert (remove_shading(photo, empty, np.zeros((SIZE, SIZE), np.int16)) == photo).all()
