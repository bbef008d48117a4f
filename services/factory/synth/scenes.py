"""Scene backdrops: the rooms and streets behind real shop photos.

Real shop photos (the FashionAI photos most of all) are taken in front of a wall of any colour,
pastel pink as often as white, with frames, windows, doors and furniture, or outdoors among cars
and plants. Before generator version 11 every on-model backdrop was a sweep, a gradient or a
fabric print, and on such photos the network called a wall of the garment's colour the top and put
the cuffs on it. A scene (:func:`scene`) is a wall of an apparel or a neutral colour with a soft
fall-off of the light, a floor below a horizon, and a few objects: frames and posters (a print
inside), windows with their bars, doors, upright poles and soft blobs; then, more often than not,
out of focus.

Version 16: the real backdrops are busier than that. On the 200 FashionAI blouses / trousers, a
third of the photos with the most edges in what we parse as background had twice the landmark
error of the plainest third (NE 0.121 / 0.103 against 0.060 / 0.043). Walls are brick, tiles or
curtains as often as plain; bushes, parked cars, shop lettering and racks of clothes join the
objects, and the scene is sharp more often than not.
"""

import cv2
import numpy as np

from services.factory.synth import textures

OBJECTS = ("frame", "poster", "window", "door", "pole", "blob", "foliage", "car", "lettering", "rack")
MAX_OBJECTS = 12
WALLS = {"plain": 0.5, "bricks": 0.2, "tiles": 0.15, "curtain": 0.15}
BLUR = 0.4  # the share of scenes out of focus


def scene(rng: np.random.Generator, size: int = 256) -> np.ndarray:
    """A backdrop ``(size, size, 3) uint8`` RGB: wall, floor and objects, maybe blurred."""
    wall = textures.garment_color(rng).astype(float) if rng.random() < 0.6 else np.full(3, rng.uniform(150, 250))
    yy, xx = np.mgrid[0:size, 0:size] / size
    light = 1.0 + rng.uniform(-0.2, 0.2) * (xx - 0.5) + rng.uniform(-0.15, 0.1) * (yy - 0.5)
    img = _wall(rng, str(rng.choice(list(WALLS), p=list(WALLS.values()))), wall, size) * light[..., None]
    horizon = int(size * rng.uniform(0.6, 1.05))
    if horizon < size:
        floor = textures.garment_color(rng).astype(float) * rng.uniform(0.4, 0.8)
        img[horizon:] = floor * (0.85 + 0.25 * yy[horizon:, :, None])
    for _ in range(int(rng.integers(2, MAX_OBJECTS + 1))):
        _draw(img, rng, str(rng.choice(OBJECTS)), size)
    if rng.random() < BLUR:
        img = cv2.GaussianBlur(img, (0, 0), rng.uniform(1, 4))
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
    elif kind == "foliage":  # a bush or a potted plant: leaves of a few greens, darker inside
        cx, cy = x + w // 2, y + h // 2
        for _ in range(int(rng.integers(80, 240))):
            green = np.array([rng.uniform(20, 110), rng.uniform(70, 170), rng.uniform(10, 80)]) * rng.uniform(0.5, 1.2)
            lx, ly = cx + rng.normal(0, w / 3), cy + rng.normal(0, h / 3)
            axes = (int(rng.integers(2, 9)), int(rng.integers(1, 5)))
            cv2.ellipse(img, (int(lx), int(ly)), axes, float(rng.uniform(0, 180)), 0, 360, _colour(green), -1)
    elif kind == "car":  # parked: a body, darker windows, two wheels, kerb-high
        y = int(size * rng.uniform(0.5, 0.8))
        cv2.rectangle(img, (x, y), (x + 2 * w, y + h // 3), colour, -1)
        cv2.rectangle(img, (x + w // 3, y - h // 4), (x + 5 * w // 3, y), colour, -1)
        glass = _colour(np.full(3, rng.uniform(30, 120)))
        cv2.rectangle(img, (x + w // 3 + 4, y - h // 4 + 4), (x + 5 * w // 3 - 4, y - 2), glass, -1)
        for wx in (x + w // 3, x + 5 * w // 3):
            cv2.circle(img, (wx, y + h // 3), max(3, h // 8), (20.0, 20.0, 20.0), -1)
            cv2.circle(img, (wx, y + h // 3), max(1, h // 20), (150.0, 150.0, 150.0), -1)
    elif kind == "lettering":  # shop signs and the captions printed over catalog photos
        text = "".join(rng.choice(list("ABCDEFGHKMNPRSTWXYZ0123456789#&")) for _ in range(int(rng.integers(2, 9))))
        scale = float(rng.uniform(0.3, 1.6)) * size / 256
        ink = np.zeros(img.shape[:2], np.uint8)  # putText draws on 8-bit images only
        cv2.putText(ink, text, (x, y + h // 2), cv2.FONT_HERSHEY_SIMPLEX, scale, 255, int(rng.integers(1, 4)))
        img[ink > 0] = colour
    elif kind == "rack":  # a rail of hanging clothes: the garments behind a model in a shop
        top = int(size * rng.uniform(0.05, 0.35))
        cv2.line(img, (x, top), (x + 2 * w, top), (90.0, 90.0, 90.0), 2)
        gx = x
        while gx < x + 2 * w:
            gw = int(rng.integers(6, 20)) * size // 256 + 2
            shade = _colour(textures.garment_color(rng))
            cv2.rectangle(img, (gx, top), (gx + gw, top + int(h * rng.uniform(0.8, 1.6))), shade, -1)
            gx += gw + int(rng.integers(0, 3))
    else:
        raise ValueError(f"unknown scene object {kind!r}")


def _wall(rng: np.random.Generator, kind: str, colour: np.ndarray, size: int) -> np.ndarray:
    """A wall ``(size, size, 3) float`` of ``colour (3,)``: plain, or brick, tiles or a curtain on it."""
    if kind not in WALLS:
        raise ValueError(f"unknown wall {kind!r}")
    img = np.ones((size, size, 1)) * colour
    if kind == "plain":
        return img
    if kind == "curtain":  # vertical folds
        period = rng.uniform(6, 20) * size / 256
        xx = np.arange(size)[None, :, None]
        return img * (0.8 + 0.2 * np.cos(2 * np.pi * xx / period + rng.uniform(0, 6.3)))
    mortar = _colour(colour * rng.uniform(0.5, 1.3))
    bh = max(3, int(rng.uniform(6, 16) * size / 256))
    bw = bh * (2 if kind == "bricks" else 1)
    if kind == "bricks":
        for row, y in enumerate(range(0, size, bh)):
            shift = (bw // 2) * (row % 2)
            for x in range(-shift, size, bw):
                shade = colour * rng.uniform(0.8, 1.15)
                cv2.rectangle(img, (x, y), (x + bw - 1, y + bh - 1), _colour(shade), -1)
    for y in range(0, size, bh):
        cv2.line(img, (0, y), (size, y), mortar, 1)
    if kind == "tiles":
        for x in range(0, size, bw):
            cv2.line(img, (x, 0), (x, size), mortar, 1)
    return img


def _colour(rgb: np.ndarray) -> tuple[float, ...]:
    """``rgb (3,)`` as the tuple OpenCV's drawing takes."""
    return tuple(float(c) for c in rgb)
