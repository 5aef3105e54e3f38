"""glTF 2.0 binary (GLB) of one triangle mesh: what Foxglove's 3D panel loads as a model.

The file holds one scene with one node and one mesh primitive: float32 POSITION and
NORMAL accessors (m, in the mesh's own frame), uint16 or uint32 indices, and a material
whose base colour is `rgba`. No textures, no extensions: three.js (Foxglove, Lichtblick)
and trimesh read it as it is. Layout (glTF 2.0 spec, "GLB File Format"): a 12-byte
header, a JSON chunk padded with spaces and a BIN chunk padded with zeros, each chunk
4-byte aligned.
"""

from __future__ import annotations

import json
import struct

import numpy as np

from dexforce_core.errors import ConfigError

MEDIA_TYPE = "model/gltf-binary"
_MAGIC, _VERSION = 0x46546C67, 2  # "glTF"
_JSON, _BIN = 0x4E4F534A, 0x004E4942
_FLOAT, _USHORT, _UINT = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_TRIANGLES = 4


def pack_glb(
    positions: np.ndarray, normals: np.ndarray, faces: np.ndarray, rgba: np.ndarray
) -> bytes:
    """The GLB of a mesh.

    Args:
        positions: (V, 3) vertex positions, m.
        normals: (V, 3) unit vertex normals.
        faces: (F, 3) vertex indices of counter-clockwise triangles.
        rgba: (4,) base colour, each in [0, 1].

    Raises:
        ConfigError: shapes disagree, an index is out of range, or a value is not finite.
    """
    pos = np.ascontiguousarray(positions, dtype="<f4")
    nrm = np.ascontiguousarray(normals, dtype="<f4")
    tri = np.asarray(faces)
    _check(pos, nrm, tri)
    small = len(pos) < 65536
    index_type, idx = (_USHORT, tri.astype("<u2")) if small else (_UINT, tri.astype("<u4"))
    blobs = [pos.tobytes(), nrm.tobytes(), idx.tobytes()]
    views, offset = [], 0
    targets = (_ARRAY_BUFFER, _ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER)
    for blob, target in zip(blobs, targets, strict=True):
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(blob), "target": target})
        offset += _pad4(len(blob))
    body = b"".join(blob + b"\0" * (_pad4(len(blob)) - len(blob)) for blob in blobs)
    primitive = {
        "attributes": {"POSITION": 0, "NORMAL": 1},
        "indices": 2,
        "material": 0,
        "mode": _TRIANGLES,
    }
    material = {
        "baseColorFactor": [float(c) for c in np.clip(rgba, 0.0, 1.0)],
        "metallicFactor": 0.0,
        "roughnessFactor": 0.8,
    }
    doc = {
        "asset": {"version": "2.0", "generator": "dexforce-studio"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [primitive]}],
        "materials": [{"pbrMetallicRoughness": material}],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": _FLOAT,
                "count": len(pos),
                "type": "VEC3",
                "min": pos.min(axis=0).tolist(),
                "max": pos.max(axis=0).tolist(),
            },
            {"bufferView": 1, "componentType": _FLOAT, "count": len(nrm), "type": "VEC3"},
            {"bufferView": 2, "componentType": index_type, "count": idx.size, "type": "SCALAR"},
        ],
        "bufferViews": views,
        "buffers": [{"byteLength": len(body)}],
    }
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (_pad4(len(text)) - len(text))
    total = 12 + 8 + len(text) + 8 + len(body)
    return b"".join(
        [
            struct.pack("<III", _MAGIC, _VERSION, total),
            struct.pack("<II", len(text), _JSON),
            text,
            struct.pack("<II", len(body), _BIN),
            body,
        ]
    )


def _pad4(n: int) -> int:
    return (n + 3) & ~3


def _check(pos: np.ndarray, nrm: np.ndarray, tri: np.ndarray) -> None:
    if pos.ndim != 2 or pos.shape[1] != 3 or len(pos) == 0 or nrm.shape != pos.shape:
        raise ConfigError(f"positions and normals must be (V, 3), got {pos.shape}, {nrm.shape}")
    if tri.ndim != 2 or tri.shape[1] != 3 or len(tri) == 0 or tri.dtype.kind not in "iu":
        raise ConfigError(f"faces must be (F, 3) integers, got {tri.dtype} {tri.shape}")
    if tri.min() < 0 or tri.max() >= len(pos):
        raise ConfigError(
            f"face indices must lie in [0, {len(pos)}), got [{tri.min()}, {tri.max()}]"
        )
    if not (np.isfinite(pos).all() and np.isfinite(nrm).all()):
        raise ConfigError("positions and normals must be finite")
