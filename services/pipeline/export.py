"""GLB export: the textured garment, and an outfit on the avatar, both skinned to the avatar's
skeleton (``services.pipeline.gltf``), so a try-on engine poses them with the avatar by LBS,
as the paper drapes once and poses by skinning.

The bind pose is the body preset's rest pose (the avatar's A-pose), in which the template is
draped; joints and weights are the template's. Our UVs follow glTF (v down) and go in as they
are. Textures are embedded as JPEG; the lossless atlas is delivered as its own PNG.
"""

from collections.abc import Mapping

import numpy as np

from api_schemas.garments import GarmentType
from services.pipeline.avatar import Avatar
from services.pipeline.gltf import MeshPart, Skeleton, glb_bytes
from services.pipeline.template import GarmentTemplate

SKIN_RGBA = (205 / 255, 160 / 255, 135 / 255, 1.0)


def skeleton(avatar: Avatar, body: str = "default") -> Skeleton:
    """The avatar's skeleton in the rest pose of ``body``."""
    if body not in avatar.bodies:
        raise KeyError(f"no body {body!r}; have {sorted(avatar.bodies)}")
    return Skeleton(avatar.bone_names, avatar.parents, avatar.bodies[body].bone_rest)


def garment_part(template: GarmentTemplate, atlas: np.ndarray, body: str = "default") -> MeshPart:
    """The template draped on ``body`` with ``atlas (s, s, 3) uint8`` as base colour, skinned."""
    return MeshPart(
        name=template.garment.value,
        vertices=template.draped(body),
        faces=template.faces,
        uv=template.uv,
        texture=np.ascontiguousarray(atlas),
        joints=template.joints,
        weights=template.weights,
        double_sided=True,  # the inside of a hem or sleeve is seen from below
        texture_format="JPEG",
    )


def garment_glb(template: GarmentTemplate, atlas: np.ndarray, avatar: Avatar) -> bytes:
    """GLB bytes of the textured garment on its own (default drape), skinned to the avatar's
    skeleton (which the file carries, without the body)."""
    return glb_bytes([garment_part(template, atlas)], skeleton(avatar))


def outfit_glb(
    avatar: Avatar, garments: Mapping[GarmentType, tuple[GarmentTemplate, np.ndarray]], body: str = "default"
) -> bytes:
    """GLB bytes of the avatar's ``body`` preset wearing each ``garment -> (template, atlas)``,
    the body and the garments skinned to one skeleton."""
    bones = skeleton(avatar, body)
    skin = MeshPart(
        name="avatar",
        vertices=avatar.bodies[body].vertices,
        faces=avatar.faces,
        joints=avatar.joints,
        weights=avatar.weights,
        color=SKIN_RGBA,
        roughness=0.7,
    )
    parts = [skin] + [garment_part(template, atlas, body) for template, atlas in garments.values()]
    return glb_bytes(parts, bones)
