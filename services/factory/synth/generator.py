"""Synthetic catalog photos with exact annotations.

Every sample is drawn from its own generator seeded by ``(seed, index)``, so samples are
reproducible one by one (shards and resumed runs give the same files). A sample is an
on-model photo (the avatar wearing an outfit, posed by LBS, with hair and shoes) or a
product shot (the garment alone on a ghost mannequin, or laid flat).

Outfits (``Config.outfits``): ``separates`` (a top and a bottom), ``skirt`` (a top over a
skirt, bare legs), ``dress`` (no supported garment at all), ``jacket`` (separates under an
open jacket). Labels: with ``garment="both"`` every supported garment worn is a target and
carries its class, landmarks and atlas coordinates; skirts, dresses and jackets
(``others``) are class ``other``. With a category or type as ``garment`` only that one is a
target and the rest of the outfit is ``other``.
"""

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.spatial import cKDTree

from api_schemas.garments import GARMENT_CLASS, LANDMARK_NAMES, Category, GarmentType, SegmentationClass
from services.factory.avatar import poses, props
from services.factory.avatar.measure import dominant_bones
from services.factory.geometry import vertex_normals
from services.factory.synth import hems, necklines, others, scenes, straps, textures
from services.factory.synth.render import Camera, Frame, Lighting, Mesh, Renderer, project
from services.pipeline.atlas import bleed, bleed_index
from services.pipeline.avatar import Avatar, load_avatar
from services.pipeline.template import load_template

SKIN_TONES = (
    np.array(
        [
            [0.93, 0.72, 0.6],
            [0.85, 0.62, 0.48],
            [0.72, 0.5, 0.36],
            [0.55, 0.36, 0.24],
            [0.38, 0.24, 0.15],
            [0.24, 0.15, 0.1],
        ]
    )
    ** 2.2
)  # sRGB to linear
LIGHTING_PRESETS = {
    # name: key direction (towards the light), key intensity, fill direction, fill, ambient
    "softbox_front": ((0.2, 0.5, 1.0), 0.9, (-0.6, 0.2, 0.8), 0.35, 0.28),
    "key_left": ((0.9, 0.6, 0.6), 1.1, (-0.7, 0.1, 0.7), 0.2, 0.2),
    "key_right": ((-0.9, 0.6, 0.6), 1.1, (0.7, 0.1, 0.7), 0.2, 0.2),
    "high_key": ((0.0, 0.7, 1.0), 0.7, (0.0, -0.2, 1.0), 0.45, 0.45),
    "dramatic": ((0.8, 0.9, 0.2), 1.4, (-0.5, 0.0, 0.8), 0.08, 0.1),
    "warm_window": ((-0.7, 0.4, 0.7), 1.0, (0.6, 0.3, 0.7), 0.25, 0.22),
}
WARMTH = {"warm_window": (1.0, 0.88, 0.72), "dramatic": (1.0, 0.95, 0.9)}
# On-model backdrops and their probabilities; a third are rooms and streets (``scenes``, version 11;
# 0.35 and busier from version 16).
BACKGROUNDS = {
    "sweep_white": 0.2,
    "sweep_grey": 0.2,
    "sweep_color": 0.1,
    "gradient": 0.05,
    "textured": 0.1,
    "scene": 0.35,
}
# Product backdrops (version 16): shops shoot on white or light grey, and flat lays are also
# photographed on floors, beds and mats (a real flat pair of trousers on a bamboo mat had its
# hems put on the mat's slats).
PRODUCT_BACKGROUNDS = {"sweep_white": 0.6, "sweep_grey": 0.25, "surface": 0.15}
# Product shots: laid flat, on a ghost mannequin (the drape's rest pose), or a top on a hanger.
# Real product shots are mostly tops, and most of them hang (version 10: hangers 0.35 -> 0.45 and
# a top chosen over a bottom at PRODUCT_TOP, from one in two): version 9's hanging long sleeves
# were a hundred photos in 1500, and real ones had their cuffs put at the elbow.
PRODUCT_LAYOUTS = {"flat": 0.3, "ghost": 0.25, "hanger": 0.45}
PRODUCT_TOP = 0.6
# Of the bottoms drawn for a hanger, the share clipped to a trouser hanger (version 10; before,
# all went to the mannequin, and real shorts on clip hangers read as tops).
BOTTOM_CLIPS = 0.5
# Product shots of a skirt alone, class other and no target (version 10, of product shots where
# skirts are among Config.outfits): with more tops on hangers and none of these, real skirts on a
# hanger or laid flat read as tops and long sleeves.
PRODUCT_SKIRTS = 0.12
OUTFITS = {"separates": 0.58, "skirt": 0.15, "dress": 0.12, "jacket": 0.15}  # drawn among Config.outfits
# Real dresses are mostly sleeveless or short-sleeved; a long-sleeved one is a rarer case.
DRESS_BODICES = {GarmentType.tank_top: 0.5, GarmentType.tshirt: 0.35, GarmentType.long_sleeve: 0.15}
DRESS_TUCK = 0.025  # metres: a dress's skirt starts under its bodice's lower edge, with no rim in view
# How on-model photos are framed: the targets (tops to mid-thigh), the whole body, or head
# to mid-thigh; any of them with the head cut off at the chin, as many shops crop. (Version 7's
# waist-down framings made real head-to-thigh photos of a top and trousers read as a dress.)
FRAMINGS = {"garments": 0.5, "full_body": 0.25, "upper_body": 0.25}
HEADLESS = 0.25
# How far a top reaches: its torso below the armpits is scaled by a factor drawn from the
# range. Real catalogs show cropped tops and long ones (tunics, long blouses) to mid-thigh;
# without them a long top's lower half reads as a dress's skirt. Long tops are not worn over
# skirts (a skirt's flare would cut through them).
# Version 4's 28 % of long tops to 1.9 taught the network that skin and trousers at the thigh
# can be a top (real leak 7.6 % -> 9.2 %): fewer, and to the upper thigh.
TOP_LENGTHS = {"regular": (0.73, (0.9, 1.12)), "cropped": (0.12, (0.55, 0.85)), "long": (0.15, (1.25, 1.6))}
# The share of long tank tops in product shots (version 17): real long sleeveless tops and tunics
# on a mannequin or a hanger had their upper half called other, as a dress's bodice.
PRODUCT_LONG_TANKS = 0.35
# A sleeved top laid flat: sleeves spread out (the T-posed drape) or laid down along the body,
# as shops lay knits; with spread sleeves only, real flat long sleeves read as tank tops.
FLAT_SLEEVES = {"spread": 0.4, "laid": 0.6}
# Loose cuts (version 9): real catalog tops are mostly looser than a drape on the body, sleeves
# wide at the cuff and bodies boxy below the armpits. Share of tops and the ease in metres, along
# the normals, growing from nothing at the armhole (sleeves) or the armpits (body).
LOOSE_SLEEVES = (0.6, (0.01, 0.045))
LOOSE_BODY = (0.5, (0.005, 0.03))
# Long tops that flare (version 18): real tunics and long sleeveless tops are mostly A-line, wider
# at the hem than at the hips; on real product shots those on a mannequin had their upper half
# called other. Share of long tops and their ease at the hem in metres (instead of LOOSE_BODY's).
LONG_FLARE = (0.5, (0.03, 0.08))
# Long sleeves that run past the wrist (version 15). On the real FashionAI blouses the cuff lies
# 0.99 of the shoulder-to-hem distance from the shoulder at the median, 1.14 / 1.30 at the 75th /
# 90th percentile (version 13's long sleeves: 0.90 / 0.98 / 1.06), and the network put real cuffs
# too high. Share of long sleeves and the length added at the cuff in metres (of 0.46), spread
# over the sleeve beyond REACH_FROM of its length.
LONG_CUFFS = (0.5, (0.03, 0.13))
REACH_FROM = 0.4
# Bones that hold a skirt: its vertices take the skinning of the nearest vertex on these.
SKIRT_BONES = ("root", "pelvis", "spine05", "spine04", "upperleg", "lowerleg")


@dataclass(frozen=True)
class Config:
    width: int = 384
    height: int = 512
    atlas_size: int = 512
    garment: str = "both"  # both, a category or a type: which garments are targets
    tops: tuple[str, ...] = ("tshirt",)  # the top types worn, drawn uniformly
    bottoms: tuple[str, ...] = ("trousers",)
    outfits: tuple[str, ...] = ("separates",)  # keys of OUTFITS; on-model photos only
    mode: str = "model"  # model | product
    texture_families: tuple[str, ...] = textures.FAMILIES
    lighting: tuple[str, ...] = tuple(LIGHTING_PRESETS)
    bodies: tuple[str, ...] = (
        "default",
        "female_slim",
        "female_average",
        "female_heavy",
        "male_slim",
        "male_average",
        "male_heavy",
    )


@dataclass
class Sample:
    image: np.ndarray  # (h, w, 3) uint8 RGB
    segmentation: np.ndarray  # (h, w) uint8 class ids
    uv: np.ndarray  # (h, w, 3) uint16: u, v in 1/65535 and the garment class, 0 elsewhere
    record: dict = field(default_factory=dict)


def _orthonormal(m: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(m)
    return u @ vt


def _patterned(spec: textures.TextureSpec, size: int) -> np.ndarray:
    """A backdrop ``(size, size, 3) float`` of the texture ``spec`` drawn over 1.2 x 1.6 pattern units."""
    xx, y2 = np.meshgrid(np.linspace(0, 1.2, size), np.linspace(0, 1.6, size))
    return textures.render_texture(spec, xx, y2, np.zeros((size, size), int), -1, (0, 0)).astype(float)


class Generator:
    """Holds the avatar, templates and renderer of one worker process."""

    def __init__(self, config: Config) -> None:
        self.config = config
        self.avatar: Avatar = load_avatar()
        worn = {*config.tops, *config.bottoms} | ({config.garment} & set(GarmentType))
        if "jacket" in config.outfits:
            worn.add(GarmentType.long_sleeve)  # an open jacket is a long sleeve, opened
        self.templates = {g: load_template(g) for g in GarmentType if g in worn}  # only what is worn
        self.texels = {g: t.texel_pattern(config.atlas_size) for g, t in self.templates.items()}
        self.bleed = {g: bleed_index(panel) for g, (_, _, panel) in self.texels.items()}
        self.props = props.PropKit(self.avatar)
        self.renderer = Renderer(config.width, config.height)
        dom = dominant_bones(self.avatar.bone_names, self.avatar.joints, self.avatar.weights)
        self.skirt_holders = np.flatnonzero([d.startswith(SKIRT_BONES) for d in dom])

    # --- scene ------------------------------------------------------------------------------

    def _body_mix(self, rng: np.random.Generator) -> dict[str, float]:
        names = list(self.config.bodies)
        w = rng.dirichlet(np.full(len(names), 0.4))
        return {n: float(x) for n, x in zip(names, w, strict=True) if x > 1e-3}

    def _blend(self, mix: dict[str, float]):
        total = sum(mix.values())
        bodies = self.avatar.bodies
        verts = sum(w * bodies[n].vertices.astype(np.float64) for n, w in mix.items()) / total
        rest = sum(w * bodies[n].bone_rest for n, w in mix.items()) / total
        rest[:, :3, :3] = np.stack([_orthonormal(r) for r in rest[:, :3, :3]])
        drapes = {
            g: sum(w * t.draped(n).astype(np.float64) for n, w in mix.items()) / total
            for g, t in self.templates.items()
        }
        return verts, rest, drapes

    def _pose(self, rest, pose, vertices, joints, weights):
        from services.pipeline import skinning

        rotations = skinning.pose_rotations(self.avatar.bone_names, pose)
        posed = skinning.forward_kinematics(rest, self.avatar.parents, rotations)
        return skinning.skin(vertices, joints, weights, rest, posed)

    def _chest(self, garment: GarmentType) -> tuple[float, float]:
        """Pattern position of the chest centre on a top's front panel."""
        return (0.0, self.templates[garment].meta["measurements"].get("armpit_y", 1.0) - 0.1)

    def _texture(self, garment: GarmentType, spec: textures.TextureSpec) -> np.ndarray:
        x, y, panel = self.texels[garment]
        atlas = render_atlas(spec, x, y, panel, self._chest(garment), self.bleed[garment])
        return _detailed(atlas, spec)

    def _dress_textures(
        self, kind: GarmentType, pieces: dict[str, others.Piece], spec: textures.TextureSpec
    ) -> dict[str, np.ndarray]:
        """The textures of a dress's bodice (its template's atlas) and skirt (its tube uv), drawn
        as one pattern: each skirt texel takes the pattern position the bodice's front panel
        would give it if it went on down, so stripes, checks, gradients and colour blocks run on
        across the waist as they do on a dress cut in one piece."""
        t, bodice, skirt = self.templates[kind], pieces["dress"], pieces["skirt"]
        x, y, panel = self.texels[kind]
        size, front = x.shape[0], t.panel_names.index("front")
        top_y = skirt.vertices[:, 1].max()
        ring = skirt.vertices[skirt.uv[:, 1] == 0][:, [0, 2]]
        center = ring.mean(axis=0)
        radius = np.linalg.norm(ring - center, axis=1).mean()
        x_b, y_b, z_b = bodice.vertices.T
        arc = np.arctan2(x_b - center[0], z_b - center[1]) * radius  # from the front centre, round the waist
        near = (t.vertex_panel == front) & (np.abs(y_b - top_y) < 0.03) & (np.abs(arc) < 0.12)  # what the camera sees
        design = np.column_stack([arc[near], y_b[near], np.ones(near.sum())])
        coef, *_ = np.linalg.lstsq(design, t.pattern[near], rcond=None)  # (3, 2): arc, height -> pattern
        v, u = (np.mgrid[0:size, 0:size] + 0.5) / size  # the tube's uv: v in metres down from the top
        rest = np.stack([(u - 0.5) * 2 * np.pi * radius, top_y - v, np.ones_like(u)], axis=-1)
        sx, sy = (rest @ coef).transpose(2, 0, 1)
        on = np.where(v <= skirt.uv[:, 1].max() + 2 / size, front, -1)
        both = textures.render_texture(
            spec, np.vstack([x, sx]), np.vstack([y, sy]), np.vstack([panel, on]), front, self._chest(kind)
        )
        return {"dress": _detailed(bleed(both[:size], self.bleed[kind]), spec), "skirt": _detailed(both[size:], spec)}

    def _camera(self, rng, box_lo, box_hi, product: bool) -> Camera:
        c = self.config
        center = (box_lo + box_hi) / 2
        extent = box_hi - box_lo
        fov = rng.uniform(18, 38) if not product else rng.uniform(25, 35)
        aspect = c.width / c.height
        half_h = max(extent[1] / 2, extent[0] / 2 / aspect) * rng.uniform(1.06, 1.22)
        distance = half_h / np.tan(np.radians(fov) / 2) + extent[2] / 2
        yaw = np.radians(rng.uniform(-15, 15)) if not product else 0.0
        jitter = rng.uniform(-0.04, 0.04, 3) * [extent[0], extent[1], 0]
        target = center + jitter
        eye = target + distance * np.array([np.sin(yaw), rng.uniform(-0.05, 0.08), np.cos(yaw)])
        return Camera(eye, target, fov, roll_deg=float(rng.uniform(-3, 3)))

    def _lighting(self, rng) -> tuple[str, Lighting]:
        name = str(rng.choice(self.config.lighting))
        key, ki, fill, fi, amb = LIGHTING_PRESETS[name]
        tint = np.asarray(WARMTH.get(name, (1.0, 1.0, 1.0)))
        key = np.asarray(key, float) + rng.normal(0, 0.15, 3)
        fill = np.asarray(fill, float) + rng.normal(0, 0.15, 3)
        vary = rng.uniform(0.85, 1.15)
        return name, Lighting(
            key_dir=key / np.linalg.norm(key),
            key_color=tint * ki * vary,
            fill_dir=fill / np.linalg.norm(fill),
            fill_color=np.full(3, fi) * rng.uniform(0.8, 1.2),
            ambient=np.full(3, amb) * rng.uniform(0.85, 1.15),
        )

    def _background(self, rng, product: bool) -> tuple[str, np.ndarray]:
        kinds = PRODUCT_BACKGROUNDS if product else BACKGROUNDS
        kind = str(rng.choice(list(kinds), p=list(kinds.values())))
        size = 256
        if kind == "scene":
            return kind, scenes.scene(rng, size)
        yy = np.linspace(0, 1, size)[:, None, None]
        if kind == "sweep_white":
            base = np.full(3, rng.uniform(225, 255))
        elif kind == "sweep_grey":
            base = np.full(3, rng.uniform(175, 225) if product else rng.uniform(90, 210))
        elif kind == "sweep_color":
            base = textures.garment_color(rng).astype(float) * 0.6 + 90
        if kind.startswith("sweep"):
            img = base * (1.0 - 0.12 * yy) * np.ones((size, size, 1))  # darker towards the floor
        elif kind == "gradient":
            a, b = textures.garment_color(rng).astype(float), textures.garment_color(rng).astype(float)
            img = a * (1 - yy) + b * yy + np.zeros((size, size, 1))
        elif kind == "surface":  # a floor, a bed or a mat: a light, low-contrast pattern
            img = _patterned(textures.sample_spec(rng, ("noise", "stripes", "checks")), size)
            img = img * rng.uniform(0.2, 0.45) + rng.uniform(120, 170)
        else:
            img = _patterned(textures.sample_spec(rng, ("noise", "camouflage", "stripes", "checks", "floral")), size)
            if rng.random() < 0.6:  # out of focus; else sharp, as prints and posters behind models are
                img = cv2.GaussianBlur(img, (0, 0), rng.uniform(1, 6))
            img = img * rng.uniform(0.5, 0.9) + 40
        return kind, np.clip(img, 0, 255).astype(np.uint8)

    # --- sample -------------------------------------------------------------------------------

    def outfit(self, rng) -> dict[Category, GarmentType]:
        """The types worn: one top and one bottom (a single choice draws nothing from ``rng``,
        so that such streams stay as they were)."""
        c = self.config
        if c.garment in set(GarmentType):  # a forced type is always the one worn
            forced = GarmentType(c.garment)
            types = {Category.top: c.tops, Category.bottom: c.bottoms} | {forced.category: (forced.value,)}
        else:
            types = {Category.top: c.tops, Category.bottom: c.bottoms}
        return {k: GarmentType(v[0] if len(v) == 1 else rng.choice(list(v))) for k, v in types.items()}

    def style(self, rng) -> str:
        """The outfit's style, one of ``Config.outfits`` (a single one draws nothing)."""
        names = [o for o in OUTFITS if o in self.config.outfits]
        if self.config.mode == "product" or self.config.garment != "both":
            return "separates"
        if len(names) == 1:
            return names[0]
        p = np.array([OUTFITS[o] for o in names])
        return names[int(rng.choice(len(names), p=p / p.sum()))]

    def targets(self, outfit: dict[Category, GarmentType]) -> list[GarmentType]:
        g = self.config.garment
        if g == "both":
            return list(outfit.values())
        return [outfit[Category(g) if g in set(Category) else GarmentType(g).category]]

    def _others(self, style, outfit, body_rest, bone_rest, drapes, rng) -> list[tuple[str, others.Piece]]:
        """The unsupported garments of an outfit style, in rest pose on the sample's body."""
        waist = bone_rest[self.avatar.bone_index["spine04"], 1, 3] - rng.uniform(0.0, 0.04)
        holders = body_rest[self.skirt_holders]
        av = self.avatar
        out = []
        if style == "jacket":
            t = self.templates[GarmentType.long_sleeve]
            v = others.inflate(drapes[GarmentType.long_sleeve], t.faces, rng.uniform(0.012, 0.022))
            faces = others.open_front(v, t.faces, rng.uniform(0.04, 0.1))
            out.append(("jacket", others.Piece(v, faces, t.uv, t.joints, t.weights)))
        lengths = others.SKIRT_LENGTHS
        if style == "dress":
            waist += rng.uniform(-0.01, 0.1)  # natural waist up to an empire line
            top = outfit[Category.top]
            t = self.templates[top]
            cut, _ = necklines.cut(t, top, drapes[top], necklines.sample_neckline(rng))
            rest, joints, weights = self._reach(top, drapes[top], waist - 0.05, body_rest)
            faces, band = others.bodice(rest, cut, waist - 0.02, self._torso(top))  # over the skirt's top
            out.append(("dress", others.Piece(rest, faces, t.uv, joints, weights)))
            holders = np.concatenate([holders, band])
            name = str(rng.choice(list(others.DRESS_LENGTHS), p=list(others.DRESS_LENGTHS.values())))
        elif style == "skirt":
            name = str(rng.choice(list(lengths)))
        if style in ("skirt", "dress"):
            lo, hi = lengths[name]
            tuck = DRESS_TUCK if style == "dress" else 0.0
            v, faces, uv = others.skirt(holders, waist, rng.uniform(lo, hi), rng.uniform(0.0, 0.35), rng, tuck=tuck)
            body = body_rest[self.skirt_holders]
            j, w = others.bind(v, body, av.joints[self.skirt_holders], av.weights[self.skirt_holders])
            out.append(("skirt", others.Piece(v, faces, uv, j, w)))
        return out

    def top_length(self, style: str, rng, product_tank: bool = False) -> tuple[str, float]:
        """A top's length class and the scale of its torso below the armpits (a tank top's
        product shot: long at ``PRODUCT_LONG_TANKS``)."""
        names = [n for n in TOP_LENGTHS if not (n == "long" and style == "skirt")]
        p = np.array([TOP_LENGTHS[n][0] for n in names])
        if product_tank:
            long = names.index("long")
            p = np.delete(p, long) * (1 - PRODUCT_LONG_TANKS) / np.delete(p, long).sum()
            p = np.insert(p, long, PRODUCT_LONG_TANKS)
        name = names[int(rng.choice(len(names), p=p / p.sum()))]
        return name, float(rng.uniform(*TOP_LENGTHS[name][1]))

    def _torso(self, g: GarmentType) -> np.ndarray:
        """``(n,) bool``: the vertices of a top's front and back panels."""
        t = self.templates[g]
        return np.isin(t.vertex_panel, [t.panel_names.index("front"), t.panel_names.index("back")])

    def _torso_span(self, g: GarmentType, vertices: np.ndarray) -> tuple[float, float]:
        """Heights of a top's armpits (their mean) and hem centre in ``vertices (n, 3)``."""
        names, lm = LANDMARK_NAMES[g], self.templates[g].landmark_vertices
        armpit = vertices[[lm[names.index("armpit_left")], lm[names.index("armpit_right")]], 1].mean()
        return float(armpit), float(vertices[lm[names.index("hem_center")], 1])

    def _reach(self, g: GarmentType, vertices, hem_y: float, body_rest):
        """A top's ``vertices (n, 3)`` lengthened (:meth:`_lengthen`) so that its hem reaches down
        to ``hem_y`` at least: a dress's bodice must go on under its skirt's top, however short
        the top it is cut from."""
        armpit, hem = self._torso_span(g, vertices)
        return self._lengthen(g, vertices, max(1.0, (armpit - hem_y) / max(armpit - hem, 1e-6)), body_rest)

    def _lengthen(self, g: GarmentType, vertices, scale: float, body_rest):
        """A top's ``vertices (n, 3)`` with its torso panels below the armpits scaled by
        ``scale`` downwards, and the skinning ``(joints, weights)`` that poses them: what now
        hangs below the top's own hem follows the nearest trunk or leg vertex, as a skirt does."""
        t = self.templates[g]
        armpit, hem = self._torso_span(g, vertices)
        torso = self._torso(g)
        move = torso & (vertices[:, 1] < armpit)
        out = vertices.copy()
        out[move, 1] = armpit - (armpit - vertices[move, 1]) * scale
        joints, weights = t.joints, t.weights
        below = out[:, 1] < hem
        if body_rest is not None and below.any():
            av = self.avatar
            holders = self.skirt_holders
            j, w = others.bind(out[below], body_rest[holders], av.joints[holders], av.weights[holders])
            joints, weights = joints.copy(), weights.copy()
            joints[below], weights[below] = j, w
            out[below] += 0.012 * vertex_normals(out, t.faces)[below]  # over the bottom's legs
        return out, joints, weights

    def sleeve_reach(self, g: GarmentType, rng) -> float:
        """The metres a top's sleeves reach past the drafted cuff (``LONG_CUFFS``; long sleeves only)."""
        if g is not GarmentType.long_sleeve or rng.random() >= LONG_CUFFS[0]:
            return 0.0
        return float(rng.uniform(*LONG_CUFFS[1]))

    def _reach_past_cuffs(self, g: GarmentType, vertices: np.ndarray, reach: float) -> np.ndarray:
        """A top's ``vertices (n, 3)`` with each sleeve ``reach`` metres longer at the cuff: the
        sleeve beyond ``REACH_FROM`` of its length stretched along the line from there to the
        cuff (the drapes' arms are straight), the cuff ring moved whole."""
        if reach <= 0:
            return vertices
        t = self.templates[g]
        names, lm = LANDMARK_NAMES[g], t.landmark_vertices
        out = vertices.copy()
        for side in ("left", "right"):
            sleeve = t.vertex_panel == t.panel_names.index(f"sleeve_{side[0]}")
            shoulder = vertices[lm[names.index(f"shoulder_{side}")]]
            ends = vertices[[lm[names.index(f"cuff_{side}_outer")], lm[names.index(f"cuff_{side}_inner")]]]
            cuff = ends.mean(axis=0)
            axis = cuff - shoulder
            span = float(axis @ axis)
            along = (vertices[sleeve] - shoulder) @ axis / span
            ring = vertices[sleeve][np.abs(along - REACH_FROM) < 0.05].mean(axis=0)
            unit = (cuff - ring) / np.linalg.norm(cuff - ring)
            start = ((ends - shoulder) @ axis).min() / span  # the cuff's edge is slanted
            out[sleeve] += reach * np.clip((along - REACH_FROM) / (start - REACH_FROM), 0, 1)[:, None] * unit
        return out

    def _loosen(
        self, g: GarmentType, vertices: np.ndarray, rng, long: bool = False
    ) -> tuple[np.ndarray, dict[str, float]]:
        """A top's ``vertices (n, 3)`` made looser (``LOOSE_*``): sleeves pushed out along their
        normals by up to their ease at the cuff, the body by up to its ease at the hem (a
        ``long`` top's flared by ``LONG_FLARE``). Returns the vertices and the eases drawn, in metres."""
        t = self.templates[g]
        names, lm = LANDMARK_NAMES[g], t.landmark_vertices
        normals = vertex_normals(vertices, t.faces)
        push = np.zeros(len(vertices))
        ease = {"sleeves": 0.0, "body": 0.0}
        flare = long and rng.random() < LONG_FLARE[0]
        if flare or rng.random() < LOOSE_BODY[0]:
            ease["body"] = float(rng.uniform(*(LONG_FLARE if flare else LOOSE_BODY)[1]))
            armpit, hem = self._torso_span(g, vertices)
            torso = self._torso(g)
            push[torso] = ease["body"] * np.clip((armpit - vertices[torso, 1]) / max(armpit - hem, 1e-6), 0, 1)
        if t.landmark_present[names.index("cuff_left_outer")] and rng.random() < LOOSE_SLEEVES[0]:
            ease["sleeves"] = float(rng.uniform(*LOOSE_SLEEVES[1]))
            for side in ("left", "right"):
                sleeve = t.vertex_panel == t.panel_names.index(f"sleeve_{side[0]}")
                shoulder = vertices[lm[names.index(f"shoulder_{side}")]]
                axis = vertices[lm[names.index(f"cuff_{side}_outer")]] - shoulder
                along = (vertices[sleeve] - shoulder) @ axis / max(float(axis @ axis), 1e-9)
                push[sleeve] = ease["sleeves"] * np.clip(along, 0, 1) ** 0.7
        return vertices + push[:, None] * normals, {k: round(v, 4) for k, v in ease.items()}

    def sample(self, seed: int, index: int) -> Sample:
        """Sample ``index`` of the stream ``seed``; ``seed % 4`` is the split code, which the
        texture seeds keep, so that splits never share a texture."""
        rng = np.random.default_rng([seed, index])
        c = self.config
        product = c.mode == "product"
        outfit = self.outfit(rng)
        style = self.style(rng)
        alone = product and "skirt" in c.outfits and rng.random() < PRODUCT_SKIRTS  # a skirt, nothing else
        if alone:
            style = "skirt"
        if style == "dress":  # the dress's own bodice; it wears no supported garment
            kinds = [k for k in DRESS_BODICES if k in self.templates]
            p = np.array([DRESS_BODICES[k] for k in kinds])
            outfit = {**outfit, Category.top: kinds[int(rng.choice(len(kinds), p=p / p.sum()))]}
        worn = {
            "separates": outfit,
            "jacket": outfit,
            "skirt": {Category.top: outfit[Category.top]},
            "dress": {},
        }[style]
        targets = [] if alone else self.targets(worn)
        if product and targets:  # one garment per product shot
            tops = [g for g in targets if g.category is Category.top]
            pick = (
                tops
                if tops and (len(tops) == len(targets) or rng.random() < PRODUCT_TOP)
                else [g for g in targets if g not in tops]
            )
            targets = [pick[int(rng.integers(len(pick)))]]
        mix = self._body_mix(rng)
        body_rest, bone_rest, drapes = self._blend(mix)
        layout = str(rng.choice(list(PRODUCT_LAYOUTS), p=list(PRODUCT_LAYOUTS.values()))) if product else "model"
        if (
            layout == "hanger"
            and (not targets or targets[0].category is not Category.top)
            and rng.random() >= BOTTOM_CLIPS
        ):
            layout = "ghost"  # the other bottoms on a hanger go to the mannequin
        if product:
            mode, pose = "product", (poses.hanging_pose(rng, self.avatar) if layout == "hanger" else {})
        else:
            mode, pose = poses.sample_pose(rng, self.avatar)
        av = self.avatar
        specs, meshes, posed_garments, sunk = {}, [], {}, {}
        body_posed = self._pose(bone_rest, pose, body_rest, av.joints, av.weights)
        body_normals = vertex_normals(body_posed, av.faces)
        tree = cKDTree(body_posed)
        flat = layout == "flat"
        wear = list(targets) if product else list(worn.values())
        lengths, laid_out, cut_necks, faces, moved, eases, reaches, snaps = {}, {}, {}, {}, {}, {}, {}, {}
        for g in wear:
            t = self.templates[g]
            rest, joints, weights = drapes[g], t.joints, t.weights
            faces[g] = t.faces
            if g.category is Category.top:
                cut_straps = straps.sample_straps(rng) if g is GarmentType.tank_top else None
                if cut_straps is not None:
                    cut_necks[g] = cut_straps
                    faces[g], moved[g], snaps[g] = straps.cut(t, g, rest, cut_straps)
                    rest = rest + snaps[g]
                else:
                    cut_necks[g] = necklines.sample_neckline(rng)
                    faces[g], moved[g] = necklines.cut(t, g, rest, cut_necks[g])
                lengths[g], scale = self.top_length(style, rng, product and g is GarmentType.tank_top)
                band_y = rest[t.landmark_vertices[LANDMARK_NAMES[g].index("hem_center")], 1] + 0.08
                rest, joints, weights = self._lengthen(g, rest, scale, body_rest)
                reaches[g] = self.sleeve_reach(g, rng)
                rest = self._reach_past_cuffs(g, rest, reaches[g])
                rest, eases[g] = self._loosen(g, rest, rng, lengths[g] == "long")
                band = rest[:, 1] < band_y  # the top's hem lies over the bottom's waistband
                rest = rest + band[:, None] * 0.007 * vertex_normals(rest, t.faces)
            elif g is GarmentType.trousers:
                lengths[g], share = hems.sample_length(rng)
                faces[g], moved[g] = hems.cut_legs(t, g, rest, share)
            if flat:
                if g.category is not Category.top:
                    v = t.vertices.astype(np.float64)
                else:
                    sleeved = g in (GarmentType.tshirt, GarmentType.long_sleeve)
                    laid_out[g] = (
                        str(rng.choice(list(FLAT_SLEEVES), p=list(FLAT_SLEEVES.values()))) if sleeved else "spread"
                    )
                    if laid_out[g] == "laid":
                        v = self._pose(bone_rest, poses.laid_pose(rng, av), rest, joints, weights)
                    else:
                        tpose = self._reach_past_cuffs(g, t.vertices_tpose.astype(np.float64), reaches[g])
                        tpose = tpose + snaps.get(g, 0.0)  # a camisole's edges: the torso is posed alike
                        v = self._lengthen(g, tpose, scale, None)[0]
                v = v.copy()
                v[:, 2] = v[:, 2] * 0.04
            else:
                v = self._pose(bone_rest, pose, rest, joints, weights)
                v, sunk[g.value] = _push_out(v, body_posed, body_normals, tree, 0.004)
            posed_garments[g] = v
            target = g in targets
            spec = (
                textures.sample_spec(rng, c.texture_families, residue=seed % 4)
                if target
                else textures.TextureSpec(
                    "solid", int(rng.integers(2**31 - 1)), {"colors": [textures.garment_color(rng).tolist()] * 4}
                )
            )
            specs[g] = spec
            meshes.append(
                Mesh(
                    v,
                    faces[g],
                    GARMENT_CLASS[g] if target else SegmentationClass.other,
                    uv=t.uv,
                    texture=self._texture(g, spec),
                    garment_id=GARMENT_CLASS[g] if target else 0,  # the UV map's garment id is its class
                    gloss=0.03,
                )
            )
        other_specs = {}
        pieces = self._others(style, outfit, body_rest, bone_rest, drapes, rng) if alone or not product else []
        fabric = textures.sample_spec(rng, c.texture_families, residue=seed % 4)  # a dress is one fabric
        dress = self._dress_textures(outfit[Category.top], dict(pieces), fabric) if style == "dress" else {}
        for name, piece in pieces:
            v = self._pose(bone_rest, pose, piece.vertices, piece.joints, piece.weights)
            v, sunk[name] = _push_out(v, body_posed, body_normals, tree, 0.006)
            spec = fabric if style == "dress" else textures.sample_spec(rng, c.texture_families, residue=seed % 4)
            other_specs[name] = spec
            if name in dress:
                texture = dress[name]
            elif name == "jacket":  # a template's uv: its own atlas
                texture = self._texture(GarmentType.long_sleeve, spec)
            else:
                texture = _tiled_texture(spec)
            if flat:
                v = v.copy()
                v[:, 2] = v[:, 2] * 0.04
            meshes.append(Mesh(v, piece.faces, SegmentationClass.other, uv=piece.uv, texture=texture, gloss=0.03))
            posed_garments[name] = v
        skin = SKIN_TONES[rng.integers(len(SKIN_TONES))] * rng.uniform(0.9, 1.1)
        hair_style = str(rng.choice(props.HAIR_STYLES))
        hair_color = np.asarray(props.HAIR_COLORS[rng.integers(len(props.HAIR_COLORS))])
        if not product:
            meshes.append(Mesh(body_posed, av.faces, SegmentationClass.skin, albedo=tuple(skin), gloss=0.12, wrap=0.35))
            hair = self.props.hair(body_rest, hair_style, rng)
            hv = self._pose(bone_rest, pose, hair.vertices, hair.joints, hair.weights)
            meshes.append(Mesh(hv, hair.faces, SegmentationClass.hair, albedo=tuple(hair_color), gloss=0.3))
            shoes = self.props.shoes(body_rest)
            sv = self._pose(bone_rest, pose, shoes.vertices, shoes.joints, shoes.weights)
            shoe_color = (textures.garment_color(rng) / 255.0) ** 2.2
            meshes.append(Mesh(sv, shoes.faces, SegmentationClass.other, albedo=tuple(shoe_color)))
        if layout == "hanger":  # labelled background: the garment masks leave it out
            g = targets[0] if targets else "skirt"
            garment = posed_garments[g]
            if g == "skirt":  # clipped to the waistband's sides
                rim = garment[garment[:, 1] > garment[:, 1].max() - 0.01]
                left, right = rim[rim[:, 0].argmin()], rim[rim[:, 0].argmax()]
                hv, hf = props.clip_hanger(left, right, rng)
            elif g.category is Category.top:  # the hook out of the collar
                near = garment[np.abs(garment[:, 0]) < 0.03]
                neck = np.array([0.0, near[:, 1].max() - 0.01, near[:, 2].mean()])
                hv, hf = props.hanger(neck, rng)
            else:  # a trouser hanger clipped to the waistband's corners
                lm = self.templates[g].landmark_vertices
                left, right = (garment[lm[LANDMARK_NAMES[g].index(f"waist_{s}")]] for s in ("right", "left"))
                hv, hf = props.clip_hanger(left, right, rng)
            color = props.HANGER_COLORS[int(rng.integers(len(props.HANGER_COLORS)))]
            meshes.append(Mesh(hv, hf, SegmentationClass.background, albedo=color, gloss=0.2))
        framing = "garments"
        if product:
            frame_pts = np.concatenate([posed_garments[g] for g in targets or posed_garments])
        else:
            names = list(FRAMINGS) if targets else ["full_body", "upper_body"]
            p = np.array([FRAMINGS[f] for f in names])
            framing = names[int(rng.choice(len(names), p=p / p.sum()))]
            frame_pts = np.concatenate([posed_garments[g] for g in targets]) if framing == "garments" else body_posed
        lo, hi = frame_pts.min(axis=0), frame_pts.max(axis=0)
        if framing == "garments" and not product and all(g.category is Category.top for g in targets):
            lo[1] -= rng.uniform(0.05, 0.25)  # tops: to mid-thigh
            hi[1] += rng.uniform(0.02, 0.15)
        elif framing == "upper_body":
            crotch = bone_rest[av.bone_index["upperleg01.L"], 1, 3]
            lo[1] = crotch - rng.uniform(0.05, 0.3)
        if not product and rng.random() < HEADLESS:  # cut at the chin
            chin = self._pose(bone_rest, pose, bone_rest[av.bone_index["head"], :3, 3][None], *_rigid("head", av))
            # The camera adds a margin of about a tenth of the box above it: the frame's top
            # edge lands between the nose and the collarbones.
            top = float(chin[0, 1]) - rng.uniform(0.0, 0.06)
            hi[1] = min(hi[1], top - 0.1 * (top - lo[1]))
            framing += "_headless"
        camera = self._camera(rng, lo, hi, product)
        light_name, lighting = self._lighting(rng)
        bg_name, background = self._background(rng, product)
        frame = self.renderer.render(meshes, camera, lighting, background)
        image = _camera_effects(frame.color, rng)
        landmarks = {g.value: self._landmarks(g, posed_garments[g], frame, moved.get(g)).tolist() for g in targets}
        uv = np.zeros((c.height, c.width, 3), np.uint16)
        garment_px = frame.garment > 0
        uv[garment_px, :2] = frame.uv[garment_px]
        uv[garment_px, 2] = frame.garment[garment_px]
        record = {
            "index": index,
            "mode": {"flat": "product_flat", "hanger": "product_hanger"}.get(layout, c.mode),
            "garments": {
                g.value: {"landmarks": landmarks[g.value], "texture": specs[g].to_json()}
                | ({"length": lengths[g]} if g in lengths else {})
                | ({"sleeves": laid_out[g]} if g in laid_out else {})
                | ({"ease": eases[g]} if g in eases else {})
                | ({"reach": round(reaches[g], 4)} if reaches.get(g) else {})
                | ({"neckline": cut_necks[g].to_json()} if g in cut_necks else {})
                for g in targets
            },
            "other": {g.value: specs[g].to_json() for g in wear if g not in targets}
            | {name: spec.to_json() for name, spec in other_specs.items()},
            "outfit": style,
            "framing": framing,
            "camera": {
                "eye": camera.eye.round(4).tolist(),
                "target": camera.target.round(4).tolist(),
                "fov_deg": round(camera.fov_deg, 3),
                "roll_deg": round(camera.roll_deg, 3),
            },
            "pose": mode,
            "body": {k: round(v, 4) for k, v in mix.items()},
            "skin": [round(float(s), 4) for s in skin],
            "hair": None if product else {"style": hair_style, "color": hair_color.round(3).tolist()},
            "lighting": light_name,
            "background": bg_name,
            # Share of garment vertices that LBS left inside the skin, moved back out.
            "pushed_out": {k: round(v, 4) for k, v in sunk.items()},
        }
        return Sample(image=image, segmentation=frame.classes, uv=uv, record=record)

    def _landmarks(
        self, garment: GarmentType, vertices: np.ndarray, frame: Frame, moved: dict[str, int] | None = None
    ) -> np.ndarray:
        """``(l, 3)`` pixel x, y and visibility (2 visible, 1 occluded, 0 outside the frame or
        absent from the type, at 0, 0); ``moved``: landmark name -> its vertex on a cut neckline
        or hem."""
        c = self.config
        template = self.templates[garment]
        index = template.landmark_vertices.copy()
        for name, vertex in (moved or {}).items():
            index[LANDMARK_NAMES[garment].index(name)] = vertex
        pts = vertices[index]
        xy, depth = project(pts, frame.mvp, c.width, c.height)
        out = np.zeros((len(pts), 3))
        out[:, :2] = xy
        for i, ((x, y), d) in enumerate(zip(xy, depth, strict=True)):
            if not template.landmark_present[i]:  # the type has none (a tank top's cuffs)
                out[i, :2] = 0
                continue
            if not (0 <= x < c.width and 0 <= y < c.height) or not 0 < d < 1:
                continue
            # Visible when its 3x3 neighbourhood shows its own garment and a surface no more
            # than 1 cm in front of it: landmarks sit on garment outlines, so one clear pixel
            # suffices, but the backdrop beside a hand that covers a hem is not the garment.
            window = frame.depth_at(int(x), int(y))
            front = _linear_depth(window.max()) >= _linear_depth(d) - 0.01
            ix, iy = int(x), int(y)
            own = frame.classes[max(iy - 1, 0) : iy + 2, max(ix - 1, 0) : ix + 2] == GARMENT_CLASS[garment]
            out[i, 2] = 2 if front and own.any() else 1
        return np.round(out, 3)


def _linear_depth(d, near: float = 0.05, far: float = 20.0):
    z = 2.0 * np.asarray(d) - 1.0
    return 2.0 * near * far / (far + near - z * (far - near))


def _push_out(points, body, normals, tree, margin: float) -> tuple[np.ndarray, float]:
    """Move garment points that LBS sank into the body back out along the skin normal.

    Returns the points and the share of them that were inside the skin.
    """
    _, idx = tree.query(points)
    depth = np.einsum("ij,ij->i", points - body[idx], normals[idx])
    inside = depth < margin
    out = points.copy()
    out[inside] += (margin - depth[inside])[:, None] * normals[idx[inside]]
    return out, float((depth < 0).mean())


def render_atlas(spec, x, y, panel, chest, nearest: np.ndarray) -> np.ndarray:
    """The ground-truth atlas ``(s, s, 3) uint8`` of a texture spec, bled past the panels
    (gaps filled from the ``nearest`` panel texel of :func:`bleed_index`, so mip-mapping does not
    show seams)."""
    atlas = textures.render_texture(spec, x, y, panel, 0, chest)
    return bleed(atlas, nearest)


def _rigid(bone: str, avatar: Avatar) -> tuple[np.ndarray, np.ndarray]:
    """Skinning ``(joints (1, 4), weights (1, 4))`` of a point moved by ``bone`` alone."""
    return np.array([[avatar.bone_index[bone], 0, 0, 0]]), np.array([[1.0, 0.0, 0.0, 0.0]])


def _detailed(texture: np.ndarray, spec: textures.TextureSpec) -> np.ndarray:
    """``texture (h, w, 3) uint8`` shaded with the knit or weave of its fabric."""
    return np.clip(texture * textures.fabric_detail(texture.shape[:2], spec.seed)[..., None], 0, 255).astype(np.uint8)


def _tiled_texture(spec: textures.TextureSpec, size: int = 256) -> np.ndarray:
    """A fabric texture ``(size, size, 3) uint8`` over a 1.2 x 0.9 m pattern, for a tube uv."""
    xx, yy = np.meshgrid(np.linspace(0, 1.2, size), np.linspace(0, 0.9, size))
    return _detailed(textures.render_texture(spec, xx, yy, np.zeros((size, size), int), -1, (0, 0)), spec)


def _camera_effects(image: np.ndarray, rng) -> np.ndarray:
    """What cameras and shops do to photos: a colour cast, blur or sharpening, sensor noise,
    and JPEG with chroma subsampling."""
    img = image.astype(np.float32)
    if rng.random() < 0.5:
        img *= rng.uniform(0.93, 1.07, 3)
    if rng.random() < 0.3:
        img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.3, 0.8))
    elif rng.random() < 0.3:  # unsharp masking
        img += rng.uniform(0.3, 1.0) * (img - cv2.GaussianBlur(img, (0, 0), rng.uniform(0.8, 1.6)))
    noise = np.empty(image.shape, np.float32)
    cv2.setRNGSeed(int(rng.integers(2**31 - 1)))
    cv2.randn(noise, 0, rng.uniform(0.5, 2.5))
    out = np.clip(img + noise, 0, 255).astype(np.uint8)
    if rng.random() < 0.5:  # OpenCV's encoder subsamples chroma 4:2:0 by default
        bgr = cv2.cvtColor(out, cv2.COLOR_RGB2BGR)
        _, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(60, 96))])
        out = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return out
