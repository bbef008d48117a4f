"""Scene backdrops: the rooms and streets behind real shop photos.

Real shop photos (the FashionAI photos most of all) are taken in front of a wall of any colour,
pastel pink as often as white, with frames, windows, doors and furniture, or outdoors among cars
and plants. Before generator version 11 every on-model backdrop was a sweep, a gradient or a
fabric print, and on such photos the network called a wall of the garment's colour the top and put
the cuffs on it. A scene (:func:`scene`) is a wall of an apparel or a neutral colour with a soft
fall-off of the light, a floor below a horizon, and a few objects: frames and posters (a print
inside), windows with their bars, doors, upright poles and soft blobs; then, more often than not,
out of focus.
"""

import cv2
import numpy as np

from services.factory.synth import textures

OBJECTS = ("frame", "poster", "window", "door", "pole", "blob")
MAX_OBJECTS = 8


def scene(rng: np.random.Generator, size: int = 256) -> np.ndarray:
    """A backdrop ``(size, size, 3) uint8`` RGB: wall, floor and objects, maybe blurred."""
    wall = textures.garment_color(rng).astype(float) if rng.random() < 0.6 else np.full(3, rng.uniform(150, 250))
    yy, xx = np.mgrid[0:size, 0:size] / size
    light = 1.0 + rng.uniform(-0.2, 0.2) * (xx - 0.5) + rng.uniform(-0.15, 0.1) * (yy - 0.5)
    img = wall * light[..., None]
    horizon = int(size * rng.uniform(0.6, 1.05))
    if horizon < size:
        floor = textures.garment_color(rng).astype(float) * rng.uniform(0.4, 0.8)
        img[horizon:] = floor * (0.85 + 0.25 * yy[horizon:, :, None])
    for _ in range(int(rng.integers(2, MAX_OBJECTS + 1))):
        _draw(img, rng, str(rng.choice(OBJECTS)), size)
    if rng.random() < 0.6:
        img = cv2.GaussianBlur(img, (0, 0), rng.uniform(1, 5))
    return np.clip(img, 0, 255).astype(np.uint8)


def _draw(img: np.ndarray, rng: np.random.Generator, kind: str, size: int) -> None:
    """One object of ``kind`` drawn into ``img (size, size, 3) float`` in place."""
    colour = _colour(textures.garment_color(rng))
    w, h = (int(size * rng.uniform(*r)) for r in ((0.08, 0.4), (0.1, 0.5)))
    x, y = int(rng.integers(-w // 2, size)), int(rng.integers(-h // 2, size))
    if kind == "frame":
        cv2.rectangle(img, (x, y), (x + w, y + h), colour, int(rng.integers(1, 6)))
    elif kind == "poster":
        y0, y1, x0, x1 = max(y, 0), min(y + h, size), max(x, 0), min(x + w, size)
        if y1 > y0 and x1 > x0:
            spec = textures.sample_spec(rng, ("stripes", "checks", "floral", "dots", "colorblock", "noise"))
            scale = 1.2 * rng.uniform(0.5, 1.5) / size  # texture units per pixel, as a textured backdrop's
            u, v = np.meshgrid(np.arange(x1 - x0) * scale, np.arange(y1 - y0) * scale)
            patch = textures.render_texture(spec, u, v, np.zeros(u.shape, int), -1, (0, 0))
            img[y0:y1, x0:x1] = patch.astype(float)
    elif kind == "window":
        sky = np.array([rng.uniform(170, 255), rng.uniform(190, 255), rng.uniform(210, 255)])
        cv2.rectangle(img, (x, y), (x + w, y + h), _colour(sky), -1)
        bar = _colour(np.full(3, rng.uniform(40, 250)))
        cv2.rectangle(img, (x, y), (x + w, y + h), bar, int(rng.integers(2, 6)))
        cv2.line(img, (x + w // 2, y), (x + w // 2, y + h), bar, int(rng.integers(1, 4)))
        cv2.line(img, (x, y + h // 2), (x + w, y + h // 2), bar, int(rng.integers(1, 4)))
    elif kind == "door":
        cv2.rectangle(img, (x, int(size * 0.2)), (x + w // 2 + 10, size), colour, -1)
    elif kind == "pole":
        cv2.rectangle(img, (x, 0 if rng.random() < 0.5 else y), (x + max(2, w // 8), size), colour, -1)
    elif kind == "blob":
        axes = (max(2, w // 2), max(2, h // 2))
        cv2.ellipse(img, (x, y), axes, float(rng.uniform(0, 180)), 0, 360, colour, -1)
    else:
        raise ValueError(f"unknown scene object {kind!r}")


def _colour(rgb: np.ndarray) -> tuple[float, ...]:
    """``rgb (3,)`` as the tuple OpenCV's drawing takes."""
    return tuple(float(c) for c in rgb)
