"""``make assets``: rebuild the avatar, the garment templates, their GLBs and previews.

Usage: ``python -m services.factory.assets [--garment all|<type>] [--skip-avatar]``
"""

import argparse
import time
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from api_schemas.garments import GarmentType
from services.factory.avatar import body as body_factory
from services.factory.garments.template import build_template
from services.factory.preview import Drawable, render
from services.pipeline.avatar import AVATAR_DIR, Avatar, load_avatar
from services.pipeline.gltf import MeshPart, Skeleton, write_glb
from services.pipeline.template import TEMPLATE_DIR, GarmentTemplate, load_template

ROOT = Path(__file__).resolve().parents[2]
IMAGES = ROOT / "docs" / "images"
PANEL_COLORS = [(66, 133, 244), (219, 68, 55), (244, 180, 0), (15, 157, 88), (171, 71, 188), (0, 172, 193)]
SKIN = (0.87, 0.72, 0.62)


def checker_atlas(template: GarmentTemplate, cells: int = 32) -> np.ndarray:
    """Preview texture ``(s, s, 3) uint8``: a checker tinted per panel, landmarks marked."""
    size = template.atlas_size
    yy, xx = np.mgrid[0:size, 0:size]
    checker = ((xx // (size // cells) + yy // (size // cells)) % 2).astype(np.float32)
    atlas = np.full((size, size, 3), 255, np.uint8)
    for i, panel in enumerate(template.meta["panels"]):
        poly = (np.asarray(panel["uv_polygon"]) * size).astype(np.int32)
        mask = np.zeros((size, size), np.uint8)
        cv2.fillPoly(mask, [poly], 1)
        # Bleed a few pixels past the outline so seams do not show white.
        mask = cv2.dilate(mask, np.ones((9, 9), np.uint8)).astype(bool)
        color = np.asarray(PANEL_COLORS[i % len(PANEL_COLORS)], np.float32)
        shade = (0.55 + 0.45 * checker[..., None]) * color + (1 - checker[..., None]) * 40
        atlas[mask] = np.clip(shade[mask], 0, 255).astype(np.uint8)
    for lm in (lm for lm in template.meta["landmarks"] if not lm.get("absent")):
        u, v = (np.asarray(lm["uv"]) * size).astype(int)
        cv2.circle(atlas, (int(u), int(v)), size // 70, (0, 0, 0), -1)
        cv2.circle(atlas, (int(u), int(v)), size // 110, (255, 255, 255), -1)
    return atlas


def export_avatar(avatar: Avatar, out_dir: Path) -> None:
    rest = avatar.bodies["default"]
    skeleton = Skeleton(avatar.bone_names, avatar.parents, rest.bone_rest)
    part = MeshPart(
        "avatar", rest.vertices, avatar.faces, joints=avatar.joints, weights=avatar.weights, color=(*SKIN, 1.0)
    )
    write_glb(out_dir / "avatar_apose.glb", [part], skeleton)
    skeleton.bone_posed = avatar.posed_bones(avatar.named_pose("tpose"))
    write_glb(out_dir / "avatar_tpose.glb", [part], skeleton)


def export_template(template: GarmentTemplate, avatar: Avatar, folder: Path) -> np.ndarray:
    atlas = checker_atlas(template)
    Image.fromarray(atlas).save(folder / "preview_atlas.png")
    rest = avatar.bodies["default"]
    skeleton = Skeleton(avatar.bone_names, avatar.parents, rest.bone_rest)
    garment = MeshPart(
        template.garment.value,
        template.vertices,
        template.faces,
        uv=template.uv,
        texture=atlas,
        joints=template.joints,
        weights=template.weights,
    )
    write_glb(folder / "garment.glb", [garment], skeleton)
    return atlas


def preview(templates: list[GarmentTemplate], atlases: list[np.ndarray], avatar: Avatar, name: str) -> None:
    body = avatar.bodies["default"]
    drawables = [Drawable(body.vertices, avatar.faces, SKIN)]
    drawables += [Drawable(t.vertices, t.faces, uv=t.uv, texture=a) for t, a in zip(templates, atlases, strict=True)]
    top = max(float(t.vertices[:, 1].max()) for t in templates)
    bottom = min(float(t.vertices[:, 1].min()) for t in templates)
    half_width = max(float(np.abs(t.vertices[:, 0]).max()) for t in templates)
    center = np.array([0.0, (top + bottom) / 2, 0.05])
    size = (480, 720)
    # Fit the height and the width (long sleeves reach out) into a 30-degree view.
    extent = max(top - bottom + 0.3, (2 * half_width + 0.2) * size[1] / size[0])
    distance = extent / (2 * np.tan(np.radians(15))) * 1.05
    views = [render(drawables, center + [0, 0.1, s * distance], center, size) for s in (1, -1)]
    IMAGES.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.hstack(views)).save(IMAGES / f"{name}.png")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--garment", default="all", choices=["all", *GarmentType])
    parser.add_argument("--skip-avatar", action="store_true", help="reuse models/avatars")
    args = parser.parse_args()
    start = time.perf_counter()
    if not args.skip_avatar:
        body_factory.build_avatar(AVATAR_DIR)
        print(f"avatar built in {time.perf_counter() - start:.0f} s")
    avatar = load_avatar()
    export_avatar(avatar, AVATAR_DIR)
    garments = list(GarmentType) if args.garment == "all" else [GarmentType(args.garment)]
    for garment in garments:
        build_template(garment, avatar, TEMPLATE_DIR / garment.value)
    built = {}
    for garment in GarmentType:
        if (TEMPLATE_DIR / garment.value / "template.json").exists():
            t = load_template(garment)
            built[garment] = (t, export_template(t, avatar, TEMPLATE_DIR / garment.value))
            preview([t], [built[garment][1]], avatar, f"{garment.value}_preview")
    outfit = [built[g] for g in (GarmentType.tshirt, GarmentType.trousers) if g in built]
    if len(outfit) == 2:
        preview([t for t, _ in outfit], [a for _, a in outfit], avatar, "outfit_preview")
    print(f"assets built in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
