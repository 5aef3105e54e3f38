"""Frame rows -> JSON messages of the contract's topics (see `topics`).

Quaternions are w x y z inside the project and x y z w in Foxglove messages; the
conversion happens here and nowhere else. /scene draws, per finger, a blue sphere at
`x_o`, an orange arrow along `f` (length ARROW_M_PER_N * |f|) and an orange cube at the
target, so Foxglove's 3D panel shows a demo with no extension.

The /tf, /scene and /hand/joints messages are ~500 numbers per frame; they are built from
templates whose constant parts are encoded once (`%r` of a Python float is its JSON
form; rows are checked finite), which halves the cost of `json.dumps` on dicts.
"""

from __future__ import annotations

import base64
import io
import json
from functools import cache

import numpy as np
from PIL import Image

from dexforce_core.recording import topics as tp
from dexforce_core.recording.events import stamp, to_ns
from dexforce_core.recording.frame import FrameLayout

ARROW_M_PER_N = 0.02
"""Force arrow length per newton of |f| in /scene (m/N)."""
SPHERE_DIAMETER_M = 0.02
CUBE_SIZE_M = 0.012
BLUE = {"r": 0.15, "g": 0.45, "b": 1.0, "a": 0.9}
ORANGE = {"r": 1.0, "g": 0.55, "b": 0.0, "a": 0.9}
_MIN_ARROW_N = 1e-6

_dumps = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
_IDENTITY = _dumps({"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0})
_POSITION = '{"pose":{"position":{"x":%r,"y":%r,"z":%r},"orientation":'
_SPHERE = (
    _POSITION
    + _IDENTITY
    + '},"size":'
    + _dumps(dict.fromkeys("xyz", SPHERE_DIAMETER_M))
    + ',"color":'
    + _dumps(BLUE)
    + "}"
)
_CUBE = (
    _POSITION
    + _IDENTITY
    + '},"size":'
    + _dumps(dict.fromkeys("xyz", CUBE_SIZE_M))
    + ',"color":'
    + _dumps(ORANGE)
    + "}"
)
_ARROW = (
    _POSITION + '{"x":%r,"y":%r,"z":%r,"w":%r}},"shaft_length":%r,"shaft_diameter":0.003,'
    '"head_length":%r,"head_diameter":0.007,"color":' + _dumps(ORANGE) + "}"
)
_ENTITY = (
    '{"timestamp":%s,"frame_id":"' + tp.WORLD_FRAME + '","id":"%s","lifetime":{"sec":0,"nsec":0},'
    '"frame_locked":false,"metadata":[],"arrows":[%s],"cubes":[%s],"spheres":[%s],'
    '"cylinders":[],"lines":[],"triangles":[],"texts":[],"models":[]}'
)
_TRANSFORM = (
    '{"timestamp":%s,"parent_frame_id":"' + tp.WORLD_FRAME + '","child_frame_id":%s,'
    '"translation":{"x":%r,"y":%r,"z":%r},"rotation":{"x":%r,"y":%r,"z":%r,"w":%r}}'
)
_JOINT = '{"name":%s,"position":%r,"velocity":%r,"effort":%r}'
Row = dict[str, np.ndarray]


def frame_messages(
    row: dict[str, np.ndarray], layout: FrameLayout, k_f: float | None
) -> list[tuple[str, bytes]]:
    """The per-frame messages of one row (see `FrameLayout.row`): [(topic, JSON bytes)]."""
    t = float(row["t"])
    st = _dumps(stamp(to_ns(t)))
    names = layout.fingers
    x_o, f, m = row["x_o"].tolist(), row["f"].tolist(), row["moment"].tolist()
    contact = row["contact"].tolist()
    tips = {
        n: {"x_o": x_o[i], "f": f[i], "moment": m[i], "contact": contact[i]}
        for i, n in enumerate(names)
    }
    out = [
        (tp.FINGERTIPS, _dumps({"t": t, "fingers": tips})),
        (tp.JOINTS, _joints(row, layout, st)),
    ]
    if layout.has_targets:
        targets = dict(zip(names, row["targets"].tolist(), strict=True))
        msg = {"targets": targets} if k_f is None else {"k_f": k_f, "targets": targets}
        out.append((tp.TARGETS, _dumps(msg)))
    if layout.has_operator:
        points = dict(zip(names, row["operator"].tolist(), strict=True))
        out.append((tp.OPERATOR, _dumps({"points": points})))
    if layout.objects:
        pos, quat = row["objects/pos"].tolist(), row["objects/quat"].tolist()
        poses = [
            {"name": n, "position": pos[k], "quat_wxyz": quat[k]}
            for k, n in enumerate(layout.objects)
        ]
        out.append((tp.OBJECTS, _dumps({"objects": poses})))
    if layout.links or layout.objects:
        out.append((tp.TF, _transforms(row, layout, st)))
    out.append((tp.SCENE, _scene(row, st, x_o)))
    return [(topic, text.encode()) for topic, text in out]


@cache
def _encoded_names(names: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(json.dumps(n) for n in names)


def _joints(row: Row, layout: FrameLayout, st: str) -> str:
    names = _encoded_names(layout.joint_names)
    q, qd, tau = row["q"].tolist(), row["qd"].tolist(), row["tau"].tolist()
    joints = ",".join(_JOINT % v for v in zip(names, q, qd, tau, strict=True))
    return '{"timestamp":' + st + ',"joints":[' + joints + "]}"


def _transforms(row: Row, layout: FrameLayout, st: str) -> str:
    parts = []
    for prefix, names in (("links", layout.links), ("objects", layout.objects)):
        if not names:
            continue
        if prefix == "objects":
            names = tuple(tp.OBJECT_FRAME_PREFIX + n for n in names)
        pos, quat = row[f"{prefix}/pos"].tolist(), row[f"{prefix}/quat"].tolist()
        for child, (x, y, z), (w, qx, qy, qz) in zip(_encoded_names(names), pos, quat, strict=True):
            parts.append(_TRANSFORM % (st, child, x, y, z, qx, qy, qz, w))
    return '{"transforms":[' + ",".join(parts) + "]}"


def _scene(row: Row, st: str, x_o: list[list[float]]) -> str:
    spheres = ",".join(_SPHERE % tuple(p) for p in x_o)
    norms = np.linalg.norm(row["f"], axis=1)
    arrows = []
    for p, quat, norm in zip(x_o, _quats_from_x(row["f"], norms), norms.tolist(), strict=True):
        if norm > _MIN_ARROW_N:
            length = norm * ARROW_M_PER_N
            head = min(0.01, 0.5 * length)
            arrows.append(_ARROW % (*p, *quat, length - head, head))
    entities = [
        _ENTITY % (st, "fingertips", "", "", spheres),
        _ENTITY % (st, "forces", ",".join(arrows), "", ""),
    ]
    if "targets" in row:
        cubes = ",".join(_CUBE % tuple(p) for p in row["targets"].tolist())
        entities.append(_ENTITY % (st, "targets", "", cubes, ""))
    return '{"deletions":[],"entities":[' + ",".join(entities) + "]}"


def _quats_from_x(vectors: np.ndarray, norms: np.ndarray) -> list[list[float]]:
    """Quaternions x y z w (Foxglove order) rotating +x onto each row of `vectors` (n, 3)."""
    u = vectors / np.maximum(norms, _MIN_ARROW_N)[:, None]
    # q = normalise(1 + x.u, x cross u), with x cross u = (0, -u_z, u_y).
    w = 1.0 + u[:, 0]
    q = np.stack([np.zeros_like(w), -u[:, 2], u[:, 1], w], axis=1)
    q[w < 1e-9] = (0.0, 0.0, 1.0, 0.0)  # u = -x: half turn about z
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.tolist()


def image_message(t: float, image: np.ndarray, fmt: str) -> bytes:
    """`foxglove.CompressedImage` JSON of an (H, W, 3) uint8 image, `fmt` "jpeg" or "png"."""
    buf = io.BytesIO()
    Image.fromarray(image, "RGB").save(buf, format="JPEG" if fmt == "jpeg" else "PNG", quality=90)
    msg = {
        "timestamp": stamp(to_ns(t)),
        "frame_id": tp.CAMERA_FRAME,
        "data": base64.b64encode(buf.getvalue()).decode("ascii"),
        "format": fmt,
    }
    return _dumps(msg).encode()
