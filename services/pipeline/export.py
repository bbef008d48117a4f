"""GLB export with trimesh: the textured garment, and an outfit on the avatar.

trimesh keeps UVs with v up (OpenGL) and flips them on glTF export; our UVs follow glTF
(v down), so they are flipped once on the way in. Textures are embedded as JPEG (trimesh
keeps a JPEG-sourced image as JPEG): a tenth of the PNG's encoding time and size, and the
lossless atlas is delivered as its own PNG.
"""

import io
from collections.abc import Mapping

import cv2
import numpy as np
import trimesh
from PIL import Image

from api_schemas.garments import GarmentType
from services.pipeline.avatar import Avatar
from services.pipeline.template import GarmentTemplate

SKIN_RGBA = (205, 160, 135, 255)


def textured_mesh(template: GarmentTemplate, atlas: np.ndarray, body: str = "default") -> trimesh.Trimesh:
    """The template draped on ``body`` with ``atlas (s, s, 3) uint8`` as base colour."""
    uv = np.column_stack([template.uv[:, 0], 1.0 - template.uv[:, 1]])
    ok, jpeg = cv2.imencode(".jpg", atlas[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 92])
    if not ok:
        raise ValueError(f"cannot encode an atlas of shape {atlas.shape}")
    material = trimesh.visual.material.PBRMaterial(
        name=f"{template.garment.value}_fabric",
        baseColorTexture=Image.open(io.BytesIO(jpeg.tobytes())),
        metallicFactor=0.0,
        roughnessFactor=0.9,
        doubleSided=True,  # the inside of a hem or sleeve is seen from below
    )
    return trimesh.Trimesh(
        vertices=template.draped(body),
        faces=template.faces,
        visual=trimesh.visual.TextureVisuals(uv=uv, material=material),
        process=False,
    )


def _glb(scene: trimesh.Scene) -> bytes:
    """GLB bytes with smooth vertex normals (area-weighted; split where the UV seams already
    split the vertices), so viewers do not shade the garments faceted."""
    buffer = io.BytesIO()
    scene.export(buffer, file_type="glb", include_normals=True)
    return buffer.getvalue()


def garment_glb(template: GarmentTemplate, atlas: np.ndarray) -> bytes:
    """GLB bytes of the textured garment on its own (default drape)."""
    scene = trimesh.Scene()
    scene.add_geometry(textured_mesh(template, atlas), geom_name=template.garment.value)
    return _glb(scene)


def outfit_glb(
    avatar: Avatar, garments: Mapping[GarmentType, tuple[GarmentTemplate, np.ndarray]], body: str = "default"
) -> bytes:
    """GLB bytes of the avatar's ``body`` preset wearing each ``garment -> (template, atlas)``."""
    if body not in avatar.bodies:
        raise KeyError(f"no body {body!r}; have {sorted(avatar.bodies)}")
    scene = trimesh.Scene()
    skin = trimesh.visual.material.PBRMaterial(
        name="skin", baseColorFactor=SKIN_RGBA, metallicFactor=0.0, roughnessFactor=0.7
    )
    avatar_mesh = trimesh.Trimesh(
        vertices=avatar.bodies[body].vertices,
        faces=avatar.faces,
        process=False,
        visual=trimesh.visual.TextureVisuals(material=skin),
    )
    scene.add_geometry(avatar_mesh, geom_name="avatar")
    for garment, (template, atlas) in garments.items():
        scene.add_geometry(textured_mesh(template, atlas, body), geom_name=garment.value)
    return _glb(scene)
