import numpy as np
import pytest
import trimesh

from api_schemas.garments import GarmentType
from services.pipeline.avatar import load_avatar
from services.pipeline.export import garment_glb, outfit_glb
from services.pipeline.template import load_template
from tests.support.gltf_validator import validate


def quadrant_atlas(size: int = 256) -> np.ndarray:
    """Red top-left, green top-right, blue bottom-left, white bottom-right."""
    a = np.zeros((size, size, 3), np.uint8)
    h = size // 2
    a[:h, :h], a[:h, h:], a[h:, :h], a[h:, h:] = (255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 255)
    return a


@pytest.mark.parametrize("garment", list(GarmentType))
def test_garment_glb_validates_and_keeps_the_uv_convention(tmp_path, garment):
    template = load_template(garment)
    path = tmp_path / "garment.glb"
    path.write_bytes(garment_glb(template, quadrant_atlas(), load_avatar()))
    (report,) = validate(path)
    assert report["numErrors"] == 0, report["errors"]
    mesh = trimesh.load(path, force="mesh", process=False)
    assert len(mesh.faces) == len(template.faces)
    # trimesh reads UVs back with v up; the texel a vertex lands on keeps its colour (up to
    # the JPEG's ringing at the quadrant edges).
    texture = np.asarray(mesh.visual.material.baseColorTexture.convert("RGB"))
    uv = mesh.visual.uv
    px = np.clip((uv[:, 0] * 256).astype(int), 0, 255), np.clip(((1 - uv[:, 1]) * 256).astype(int), 0, 255)
    expected = quadrant_atlas()[
        np.clip((template.uv[:, 1] * 256).astype(int), 0, 255), np.clip((template.uv[:, 0] * 256).astype(int), 0, 255)
    ]
    close = np.abs(texture[px[1], px[0]].astype(int) - expected).max(axis=1) < 60
    assert close.mean() > 0.97
    assert _has_normals(path)
    tree = _json(path)
    assert len(tree["skins"]) == 1 and len(tree["skins"][0]["joints"]) == len(load_avatar().bone_names)
    (mesh_node,) = [n for n in tree["nodes"] if "mesh" in n]
    assert mesh_node["skin"] == 0
    attributes = tree["meshes"][0]["primitives"][0]["attributes"]
    assert {"JOINTS_0", "WEIGHTS_0", "NORMAL", "TEXCOORD_0"} <= set(attributes)


def _json(path) -> dict:
    """The JSON chunk of a GLB."""
    import json
    import struct

    data = path.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20 : 20 + length])


def _has_normals(path) -> bool:
    """Whether every primitive of a GLB carries a NORMAL attribute."""
    tree = _json(path)
    return all("NORMAL" in p["attributes"] for m in tree["meshes"] for p in m["primitives"])


def test_outfit_glb_holds_the_avatar_and_both_garments(tmp_path):
    avatar = load_avatar()
    garments = {g: (load_template(g), quadrant_atlas()) for g in (GarmentType.long_sleeve, GarmentType.shorts)}
    path = tmp_path / "outfit.glb"
    path.write_bytes(outfit_glb(avatar, garments, body="female_average"))
    (report,) = validate(path)
    assert report["numErrors"] == 0, report["errors"]
    scene = trimesh.load(path, process=False)
    assert set(scene.geometry) == {"avatar", "long_sleeve", "shorts"}
    assert _has_normals(path)
    shorts = scene.geometry["shorts"]  # smooth: neighbouring faces share their vertices' normals
    cosine = np.einsum("ij,ij->i", shorts.vertex_normals[shorts.faces[:, 0]], shorts.face_normals)
    assert np.median(cosine) > 0.95
    with pytest.raises(KeyError, match="no body"):
        outfit_glb(avatar, garments, body="giant")
