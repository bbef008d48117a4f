"""A small binary glTF 2.0 writer for skinned, optionally textured meshes with smooth normals.

trimesh writes meshes and textures but not skins; the avatar, the templates and the delivered
garments need both, so that a try-on engine can pose a garment with the avatar's skeleton.
Textures are embedded as JPEG (a tenth of a PNG's encoding time; the lossless atlas is
delivered as its own PNG) or PNG.
"""

import io
import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

FLOAT, UINT, USHORT = 5126, 5125, 5123
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


@dataclass
class Skeleton:
    names: list[str]
    parents: np.ndarray  # (b,) int, parents[i] < i
    bone_rest: np.ndarray  # (b, 4, 4) world transforms in the bind pose
    bone_posed: np.ndarray | None = None  # (b, 4, 4) world transforms to show, or bind pose


@dataclass
class MeshPart:
    name: str
    vertices: np.ndarray  # (n, 3) float
    faces: np.ndarray  # (m, 3) int
    uv: np.ndarray | None = None  # (n, 2), glTF convention
    texture: np.ndarray | None = None  # (h, w, 3) uint8
    joints: np.ndarray | None = None  # (n, 4) int
    weights: np.ndarray | None = None  # (n, 4) float
    color: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)
    roughness: float = 0.9
    double_sided: bool = False  # a garment's inside shows at its hems and sleeves
    texture_format: str = "PNG"  # or "JPEG"


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals ``(n, 3)``."""
    v = np.asarray(vertices, dtype=np.float64)
    fn = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    idx = faces.ravel()
    normals = np.stack([np.bincount(idx, weights=np.repeat(fn[:, k], 3), minlength=len(v)) for k in range(3)], axis=1)
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)


def _quaternion(r: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of an orthonormal rotation matrix ``(3, 3)`` whose angle is near 180 degrees
    (the trace near -1, where the usual formula divides by nearly zero)."""
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    q = np.zeros(4)
    q[i] = np.sqrt(max(0.0, 1.0 + r[i, i] - r[j, j] - r[k, k])) / 2.0
    q[j] = (r[j, i] + r[i, j]) / (4 * q[i])
    q[k] = (r[k, i] + r[i, k]) / (4 * q[i])
    q[3] = (r[k, j] - r[j, k]) / (4 * q[i])
    return q


def quaternions(r: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(b, 4)`` (x, y, z, w) of rotation matrices ``r (b, 3, 3)``,
    orthonormalised first."""
    u, _, vt = np.linalg.svd(r)
    r = u @ vt
    w = np.sqrt(np.maximum(0.0, 1.0 + np.trace(r, axis1=1, axis2=2))) / 2.0
    safe = np.maximum(w, 1e-6)
    q = np.stack(
        [
            (r[:, 2, 1] - r[:, 1, 2]) / (4 * safe),
            (r[:, 0, 2] - r[:, 2, 0]) / (4 * safe),
            (r[:, 1, 0] - r[:, 0, 1]) / (4 * safe),
            w,
        ],
        axis=1,
    )
    for n in np.flatnonzero(w <= 1e-6):
        q[n] = _quaternion(r[n])
    return q / np.linalg.norm(q, axis=1, keepdims=True)


class _Builder:
    def __init__(self) -> None:
        self.blob = bytearray()
        self.gltf: dict = {
            "asset": {"version": "2.0", "generator": "garment-digitizer"},
            "buffers": [],
            "bufferViews": [],
            "accessors": [],
        }

    def view(self, data: bytes, target: int | None = None) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        entry = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if target:
            entry["target"] = target
        self.blob.extend(data)
        self.gltf["bufferViews"].append(entry)
        return len(self.gltf["bufferViews"]) - 1

    def accessor(self, array: np.ndarray, component: int, kind: str, target: int | None, bounds: bool = False) -> int:
        dtype = {FLOAT: "<f4", UINT: "<u4", USHORT: "<u2"}[component]
        array = np.ascontiguousarray(array, dtype=dtype)
        entry = {
            "bufferView": self.view(array.tobytes(), target),
            "componentType": component,
            "count": int(array.shape[0]) if kind != "SCALAR" else int(array.size),
            "type": kind,
        }
        if bounds:
            entry["min"] = array.min(axis=0).tolist()
            entry["max"] = array.max(axis=0).tolist()
        self.gltf["accessors"].append(entry)
        return len(self.gltf["accessors"]) - 1


def write_glb(path: Path, parts: list[MeshPart], skeleton: Skeleton | None = None) -> None:
    Path(path).write_bytes(glb_bytes(parts, skeleton))


def glb_bytes(parts: list[MeshPart], skeleton: Skeleton | None = None) -> bytes:
    """The GLB of ``parts``, those with joints skinned to ``skeleton`` (its bind pose is
    ``bone_rest``, the pose the part's vertices are in)."""
    b = _Builder()
    g = b.gltf
    g["meshes"], g["materials"], g["nodes"] = [], [], []
    scene_nodes = []
    skin_index = None
    if skeleton is not None:
        posed = skeleton.bone_rest if skeleton.bone_posed is None else skeleton.bone_posed
        # every bone's transform relative to its parent, orthonormalised, in one batch (per bone,
        # the inverses and SVDs were most of a GLB's time)
        parents = np.asarray(skeleton.parents)
        local = np.where((parents < 0)[:, None, None], posed, np.linalg.inv(posed[np.maximum(parents, 0)]) @ posed)
        rotations = quaternions(local[:, :3, :3]).tolist()
        for i, name in enumerate(skeleton.names):
            g["nodes"].append({"name": name, "translation": local[i, :3, 3].tolist(), "rotation": rotations[i]})
        for i, p in enumerate(skeleton.parents):
            if p >= 0:
                g["nodes"][p].setdefault("children", []).append(i)
        ibm = np.linalg.inv(skeleton.bone_rest).transpose(0, 2, 1).reshape(-1, 16)  # column-major
        g["skins"] = [
            {
                "joints": list(range(len(skeleton.names))),
                "inverseBindMatrices": b.accessor(ibm, FLOAT, "MAT4", None),
                "skeleton": 0,
            }
        ]
        skin_index = 0
        scene_nodes.append(0)
    for part in parts:
        v = np.asarray(part.vertices, np.float64)
        attributes = {
            "POSITION": b.accessor(v, FLOAT, "VEC3", ARRAY_BUFFER, bounds=True),
            "NORMAL": b.accessor(vertex_normals(v, part.faces), FLOAT, "VEC3", ARRAY_BUFFER),
        }
        material: dict = {
            "name": part.name,
            "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": part.roughness},
        }
        if part.double_sided:
            material["doubleSided"] = True
        if part.uv is not None:
            attributes["TEXCOORD_0"] = b.accessor(part.uv, FLOAT, "VEC2", ARRAY_BUFFER)
        if part.texture is not None:
            image = io.BytesIO()
            if part.texture_format == "JPEG":
                Image.fromarray(part.texture).save(image, format="JPEG", quality=92)
            else:
                Image.fromarray(part.texture).save(image, format="PNG")
            mime = "image/jpeg" if part.texture_format == "JPEG" else "image/png"
            g.setdefault("images", []).append({"bufferView": b.view(image.getvalue()), "mimeType": mime})
            g.setdefault("samplers", [{"magFilter": 9729, "minFilter": 9987}])
            g.setdefault("textures", []).append({"sampler": 0, "source": len(g["images"]) - 1})
            material["pbrMetallicRoughness"]["baseColorTexture"] = {"index": len(g["textures"]) - 1}
        else:
            material["pbrMetallicRoughness"]["baseColorFactor"] = list(part.color)
        if part.joints is not None and skin_index is not None:
            attributes["JOINTS_0"] = b.accessor(part.joints, USHORT, "VEC4", ARRAY_BUFFER)
            w = np.asarray(part.weights, np.float64)
            attributes["WEIGHTS_0"] = b.accessor(w / w.sum(axis=1, keepdims=True), FLOAT, "VEC4", ARRAY_BUFFER)
        g["materials"].append(material)
        indices = b.accessor(np.asarray(part.faces).ravel(), UINT, "SCALAR", ELEMENT_ARRAY_BUFFER)
        g["meshes"].append(
            {
                "name": part.name,
                "primitives": [{"attributes": attributes, "indices": indices, "material": len(g["materials"]) - 1}],
            }
        )
        node = {"name": part.name, "mesh": len(g["meshes"]) - 1}
        if part.joints is not None and skin_index is not None:
            node["skin"] = skin_index
        g["nodes"].append(node)
        scene_nodes.append(len(g["nodes"]) - 1)
    g["scenes"] = [{"nodes": scene_nodes}]
    g["scene"] = 0
    while len(b.blob) % 4:
        b.blob.append(0)
    g["buffers"].append({"byteLength": len(b.blob)})
    text = json.dumps(g, separators=(",", ":")).encode()
    text += b" " * ((4 - len(text) % 4) % 4)
    total = 12 + 8 + len(text) + 8 + len(b.blob)
    return b"".join(
        [
            struct.pack("<III", 0x46546C67, 2, total),
            struct.pack("<II", len(text), 0x4E4F534A) + text,
            struct.pack("<II", len(b.blob), 0x004E4942) + bytes(b.blob),
        ]
    )
