"""Procedural garment textures, drawn in physical pattern coordinates.

A texture is a ``TextureSpec`` (family, seed, parameters): small enough to store per sample
and regenerated on load. Prints are laid out in metres on the flat pattern, so stripes keep
their width on every panel and a chest print sits on the chest, as on a real garment.
"""

from dataclasses import asdict, dataclass, field

import cv2
import numpy as np

FAMILIES = (
    "solid",
    "stripes",
    "checks",
    "plaid",
    "dots",
    "floral",
    "noise",
    "camouflage",
    "gradient",
    "colorblock",
    "chest_print",
    "text",
)
WORDS = ("STUDIO", "URBAN", "BASIC", "NOVA", "WAVE", "CLUB", "SUMMER", "CITY", "ORIGINAL", "LOVE", "82", "TEAM")


@dataclass(frozen=True)
class TextureSpec:
    family: str
    seed: int
    params: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return asdict(self)


def garment_color(rng: np.random.Generator) -> np.ndarray:
    """An apparel colour ``(3,) uint8`` RGB: neutrals, darks, pastels and brights."""
    kind = rng.choice(["neutral", "dark", "pastel", "bright"], p=[0.3, 0.25, 0.2, 0.25])
    hue = rng.uniform(0, 180)
    sat, val = {
        "neutral": (rng.uniform(0, 40), rng.uniform(120, 250)),
        "dark": (rng.uniform(30, 200), rng.uniform(25, 90)),
        "pastel": (rng.uniform(40, 110), rng.uniform(190, 250)),
        "bright": (rng.uniform(150, 255), rng.uniform(140, 245)),
    }[kind]
    hsv = np.uint8([[[hue, sat, val]]])
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0]


def sample_spec(rng: np.random.Generator, families: tuple[str, ...] = FAMILIES, residue: int = 0) -> TextureSpec:
    """Draw a texture: a family from ``families`` and its parameters.

    Its seed is ``residue`` modulo 4, so splits with different residues never share a texture.
    """
    family = str(rng.choice(families))
    seed = int(rng.integers(0, 2**29)) * 4 + residue
    r = np.random.default_rng(seed)
    colors = [garment_color(r).tolist() for _ in range(4)]
    p: dict = {"colors": colors}
    if family == "stripes":
        p.update(
            width=float(r.uniform(0.004, 0.05)),
            duty=float(r.uniform(0.2, 0.6)),
            angle=float(r.choice([0.0, 90.0, 45.0, -45.0, r.uniform(0, 180)])),
        )
    elif family in ("checks", "plaid"):
        p.update(width=float(r.uniform(0.01, 0.06)), angle=float(r.choice([0.0, 45.0])))
    elif family == "dots":
        p.update(spacing=float(r.uniform(0.015, 0.06)), radius=float(r.uniform(0.15, 0.4)))
    elif family == "floral":
        p.update(tile=float(r.uniform(0.06, 0.16)), flowers=int(r.integers(2, 7)))
    elif family in ("noise", "camouflage"):
        p.update(scale=float(r.uniform(0.04, 0.15)))
    elif family == "gradient":
        p.update(direction=str(r.choice(["vertical", "horizontal"])))
    elif family == "chest_print":
        p.update(
            size=float(r.uniform(0.1, 0.25)),
            shape=str(r.choice(["circle", "star", "word", "stripe"])),
            word=str(r.choice(WORDS)),
        )
    elif family == "text":
        p.update(word=str(r.choice(WORDS)), height=float(r.uniform(0.015, 0.05)))
    return TextureSpec(family, seed, p)


def _rotate(x: np.ndarray, y: np.ndarray, angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.radians(angle_deg)
    return x * np.cos(a) + y * np.sin(a), -x * np.sin(a) + y * np.cos(a)


def _periodic_noise(rng: np.random.Generator, size: int, smooth: float) -> np.ndarray:
    """Tileable smooth noise ``(size, size)`` in [0, 1] (filtered in the Fourier domain)."""
    f = np.fft.fftfreq(size)[:, None] ** 2 + np.fft.fftfreq(size)[None, :] ** 2
    spectrum = np.fft.fft2(rng.normal(size=(size, size))) * np.exp(-f * (smooth * size) ** 2 / 2)
    n = np.real(np.fft.ifft2(spectrum))
    return (n - n.min()) / max(np.ptp(n), 1e-9)


def _tile_lookup(tile: np.ndarray, x: np.ndarray, y: np.ndarray, period: float) -> np.ndarray:
    size = tile.shape[0]
    i = (np.floor(y / period * size) % size).astype(np.int64)
    j = (np.floor(x / period * size) % size).astype(np.int64)
    return tile[i, j]


def _flower_tile(rng: np.random.Generator, colors: np.ndarray, count: int, size: int = 256) -> np.ndarray:
    tile = np.tile(colors[0], (size, size, 1)).astype(np.uint8)
    for _ in range(count):
        cx, cy = rng.integers(0, size, 2)
        r = int(rng.integers(size // 14, size // 6))
        petals = int(rng.integers(4, 9))
        color = tuple(int(c) for c in colors[1 + rng.integers(0, 3)])
        for k in range(petals):
            a = 2 * np.pi * k / petals + rng.uniform(0, 0.3)
            for dx in (-size, 0, size):  # draw wrapped copies so the tile repeats seamlessly
                for dy in (-size, 0, size):
                    px, py = int(cx + dx + r * np.cos(a)), int(cy + dy + r * np.sin(a))
                    cv2.ellipse(tile, (px, py), (r // 2, r // 4), np.degrees(a), 0, 360, color, -1, cv2.LINE_AA)
                    cv2.circle(
                        tile,
                        (int(cx + dx), int(cy + dy)),
                        max(2, r // 4),
                        tuple(int(c) for c in colors[3]),
                        -1,
                        cv2.LINE_AA,
                    )
    return tile


def _centered_text(image: np.ndarray, word: str, color, fill: float = 0.9) -> None:
    """Write ``word`` across the middle of ``image``, scaled to ``fill`` of its width."""
    h, w = image.shape[:2]
    (tw, th), _ = cv2.getTextSize(word, cv2.FONT_HERSHEY_DUPLEX, 1.0, 2)
    scale = fill * w / tw
    thick = max(1, int(scale * 2))
    (tw, th), _ = cv2.getTextSize(word, cv2.FONT_HERSHEY_DUPLEX, scale, thick)
    org = ((w - tw) // 2, (h + th) // 2)
    cv2.putText(image, word, org, cv2.FONT_HERSHEY_DUPLEX, scale, color, thick, cv2.LINE_AA)


def _word_tile(word: str, fg, bg, size: int = 256) -> np.ndarray:
    """A repeating tile of ``word`` in two offset rows."""
    tile = np.tile(np.asarray(bg, np.uint8), (size, size, 1))
    fg = tuple(int(c) for c in fg)
    row = np.tile(np.asarray(bg, np.uint8), (size // 2, size, 1))
    _centered_text(row, word, fg, fill=0.8)
    tile[: size // 2] = row
    tile[size // 2 :] = np.roll(row, size // 2, axis=1)
    return tile


def render_texture(
    spec: TextureSpec, x: np.ndarray, y: np.ndarray, panel: np.ndarray, front: int, chest: tuple[float, float]
) -> np.ndarray:
    """Colour ``(h, w, 3) uint8`` of every texel from its pattern position.

    Parameters
    ----------
    x, y : (h, w) float
      Pattern coordinates in metres of each atlas texel.
    panel : (h, w) int
      Panel index of each texel, -1 outside the panels.
    front : int
      Index of the front panel (where chest prints go).
    chest : (x, y)
      Pattern position of the chest centre on the front panel.
    """
    p, rng = spec.params, np.random.default_rng(spec.seed)
    colors = np.asarray(p["colors"], np.float32)
    out = np.empty(x.shape + (3,), np.float32)
    out[:] = colors[0]
    fam = spec.family
    if fam == "stripes":
        u, _ = _rotate(x, y, p["angle"])
        on = (u / p["width"]) % 1.0 < p["duty"]
        out[on] = colors[1]
    elif fam in ("checks", "plaid"):
        u, v = _rotate(x, y, p["angle"])
        a = (u / p["width"]) % 1.0 < 0.5
        b = (v / p["width"]) % 1.0 < 0.5
        if fam == "checks":
            out[a ^ b] = colors[1]
        else:  # overlapping bands with thin accent lines
            out[a] = 0.6 * colors[0] + 0.4 * colors[1]
            out[b] = 0.6 * out[b] + 0.4 * colors[2]
            thin = ((u / p["width"]) % 1.0 < 0.06) | ((v / p["width"]) % 1.0 < 0.06)
            out[thin] = colors[3]
    elif fam == "dots":
        s = p["spacing"]
        u, v = x / s, y / s
        v_off = v + 0.5 * (np.floor(u) % 2)
        d = np.hypot(u % 1.0 - 0.5, v_off % 1.0 - 0.5)
        out[d < p["radius"] / 2 + 0.1] = colors[1]
    elif fam == "floral":
        tile = _flower_tile(rng, colors.astype(np.uint8), p["flowers"])
        out = _tile_lookup(tile, x, y, p["tile"]).astype(np.float32)
    elif fam in ("noise", "camouflage"):
        size = 256
        field_ = _periodic_noise(rng, size, 0.06 if fam == "noise" else 0.09)
        tile_m = p["scale"] * 6
        n = _tile_lookup(field_, x, y, tile_m)
        if fam == "noise":
            out = (colors[0] * (1 - n[..., None]) + colors[1] * n[..., None]).astype(np.float32)
        else:
            levels = np.digitize(n, [0.35, 0.5, 0.65])
            out = colors[levels]
    elif fam == "gradient":
        t = y if p["direction"] == "vertical" else x
        t = (t - t[panel >= 0].min()) / max(np.ptp(t[panel >= 0]), 1e-6)
        out = (colors[0] * (1 - t[..., None]) + colors[1] * t[..., None]).astype(np.float32)
    elif fam == "colorblock":
        cut = np.quantile(y[panel >= 0], rng.uniform(0.3, 0.7))
        out[y < cut] = colors[1]
        for i in np.unique(panel[panel >= 0]):
            if rng.random() < 0.3:
                out[panel == i] = colors[2]
    elif fam == "text":
        tile = _word_tile(p["word"], colors[1], colors[0])
        out = _tile_lookup(tile, x, y, p["height"] * 6).astype(np.float32)
    if fam == "chest_print":
        _chest_print(out, spec, x, y, panel == front, chest, colors)
    return np.clip(out, 0, 255).astype(np.uint8)


def _chest_print(out, spec, x, y, on_front, chest, colors) -> None:
    p = spec.params
    size = p["size"]
    u, v = (x - chest[0]) / size, (chest[1] - y) / size  # print coordinates, v down
    inside = on_front & (np.abs(u) < 0.5) & (np.abs(v) < 0.5)
    if p["shape"] == "circle":
        out[on_front & (np.hypot(u, v) < 0.45)] = colors[1]
        out[on_front & (np.hypot(u, v) < 0.3)] = colors[2]
    elif p["shape"] == "stripe":
        out[on_front & (np.abs(v) < 0.12)] = colors[1]
        out[on_front & (np.abs(v + 0.25) < 0.05)] = colors[2]
    else:
        res = 128
        art = np.zeros((res, res), np.uint8)
        if p["shape"] == "star":
            k = np.arange(10)
            r = np.where(k % 2 == 0, 0.48, 0.2) * res
            pts = np.stack([res / 2 + r * np.sin(k * np.pi / 5), res / 2 - r * np.cos(k * np.pi / 5)], 1)
            cv2.fillPoly(art, [pts.astype(np.int32)], 255, cv2.LINE_AA)
        else:
            _centered_text(art, p["word"], 255)
        i = np.clip(((v + 0.5) * res).astype(int), 0, res - 1)
        j = np.clip(((u + 0.5) * res).astype(int), 0, res - 1)
        alpha = (art[i, j] / 255.0) * inside
        out[:] = out * (1 - alpha[..., None]) + colors[1] * alpha[..., None]


def fabric_detail(shape: tuple[int, int], seed: int, strength: float = 0.06) -> np.ndarray:
    """Multiplicative knit/weave shading ``(h, w)`` around 1.0, tileable noise plus a fine rib."""
    rng = np.random.default_rng(seed)
    noise = _periodic_noise(rng, 128, 0.02)
    h, w = shape
    tiled = np.tile(noise, (h // 128 + 1, w // 128 + 1))[:h, :w]
    rib = 0.5 + 0.5 * np.sin(np.arange(w)[None, :] * np.pi / 1.5)
    return 1.0 + strength * (tiled - 0.5) * 2 + 0.3 * strength * (rib - 0.5)
