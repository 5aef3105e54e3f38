"""The scene as Foxglove 3D models: one `foxglove.SceneUpdate` for /scene/models.

Every visible geom of the compiled scene (groups 0-2, MuJoCo's default view; alpha > 0)
is drawn in the /tf frame of its body: meshes as embedded glTF models (the mesh as MuJoCo
compiled it, so geom poses apply unchanged), boxes as cubes, spheres and ellipsoids as
spheres, cylinders as cylinders, capsules as a cylinder and two spheres. Entities are
`frame_locked`, so they follow their frame through /tf and are published once; they
never expire. A body without a frame of its own is drawn in the frame of the nearest
ancestor it is welded to (no joint in between); bodies welded to the world are drawn in
"world"; a moving body with no frame on /tf cannot be placed, so it is left out (logged).
Planes and height fields are left out too. Quaternions are x y z w here (Foxglove's).
"""

from __future__ import annotations

import base64
import json
import logging
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from dexforce_core.interop import gltf
from dexforce_core.recording import topics as tp
from dexforce_core.recording.events import stamp
from dexforce_core.transforms import quat_from_mat

if TYPE_CHECKING:
    import mujoco

log = logging.getLogger(__name__)

VISIBLE_GROUPS = 3
"""Geom groups 0..2 are drawn (MuJoCo's viewer shows these by default)."""
ENTITY_PREFIX = "model/"

_PLANE, _HFIELD, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH = range(8)
_dumps = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode


def scene_models_message(
    model: mujoco.MjModel, frames: Mapping[str, str], log_time_ns: int
) -> bytes | None:
    """The SceneUpdate JSON drawing `model`'s visible geoms, or None if it has none.

    Args:
        model: the compiled scene.
        frames: body name -> its /tf frame id (hand links, "object/<name>"); the world
            body is always "world".
        log_time_ns: the entities' timestamp (the recording's first frame).
    """
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    frame_of = {0: tp.WORLD_FRAME}
    for name, frame in frames.items():
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if body >= 0:
            frame_of[body] = frame
    entities: dict[str, dict[str, list]] = {}
    meshes: dict[int, str] = {}
    skipped = set()
    for g in range(model.ngeom):
        if model.geom_group[g] >= VISIBLE_GROUPS or _rgba(model, g)[3] <= 0:
            continue
        anchor = _anchor(model, int(model.geom_bodyid[g]), frame_of)
        if anchor is None:
            skipped.add(model.body(int(model.geom_bodyid[g])).name)
            continue
        pose = _relative_pose(data, anchor, g)
        parts = entities.setdefault(frame_of[anchor], {k: [] for k in _KINDS})
        for kind, primitive in _primitives(model, g, pose, meshes):
            parts[kind].append(primitive)
    if skipped:
        log.info(
            "no /tf frame for the moving bodies %s: left out of /scene/models", sorted(skipped)
        )
    if not entities:
        return None
    st = stamp(log_time_ns)
    return _dumps(
        {"deletions": [], "entities": [_entity(f, p, st) for f, p in entities.items()]}
    ).encode()


_KINDS = ("cubes", "spheres", "cylinders", "models")


def _entity(frame: str, parts: dict[str, list], st: dict) -> dict[str, Any]:
    return {
        "timestamp": st,
        "frame_id": frame,
        "id": ENTITY_PREFIX + frame,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": True,
        "metadata": [],
        "arrows": [],
        **{k: parts[k] for k in _KINDS},
        "lines": [],
        "triangles": [],
        "texts": [],
    }


def _anchor(model: mujoco.MjModel, body: int, frame_of: Mapping[int, str]) -> int | None:
    """The body itself or the ancestor it is welded to that has a frame; None if a joint
    (or mocap) lies in between."""
    while body not in frame_of:
        if model.body_jntnum[body] > 0 or model.body_mocapid[body] >= 0:
            return None
        body = int(model.body_parentid[body])
    return body


def _relative_pose(data: mujoco.MjData, anchor: int, g: int) -> dict[str, dict[str, float]]:
    """Pose of geom `g` in the frame of body `anchor` (constant: they are welded)."""
    R_a = data.xmat[anchor].reshape(3, 3)
    p = R_a.T @ (data.geom_xpos[g] - data.xpos[anchor])
    w, x, y, z = quat_from_mat(R_a.T @ data.geom_xmat[g].reshape(3, 3))
    return {
        "position": dict(zip("xyz", map(float, p), strict=True)),
        "orientation": {"x": float(x), "y": float(y), "z": float(z), "w": float(w)},
    }


def _rgba(model: mujoco.MjModel, g: int) -> np.ndarray:
    mat = model.geom_matid[g]
    return model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]


def _primitives(
    model: mujoco.MjModel, g: int, pose: dict, meshes: dict[int, str]
) -> list[tuple[str, dict[str, Any]]]:
    """[(kind, primitive)] drawing geom `g` at `pose` (see the module docstring)."""
    kind, size = int(model.geom_type[g]), model.geom_size[g]
    color = dict(zip("rgba", map(float, _rgba(model, g)), strict=True))
    if kind == _MESH:
        mesh = int(model.geom_dataid[g])
        if mesh not in meshes:
            meshes[mesh] = base64.b64encode(_mesh_glb(model, mesh, _rgba(model, g))).decode()
        glb = {"url": "", "media_type": gltf.MEDIA_TYPE, "data": meshes[mesh]}
        scale = {"x": 1.0, "y": 1.0, "z": 1.0}
        return [
            (
                "models",
                {"pose": pose, "scale": scale, "color": color, "override_color": True, **glb},
            )
        ]
    if kind == _BOX:
        return [("cubes", {"pose": pose, "size": _vec(2 * size), "color": color})]
    if kind in (_SPHERE, _ELLIPSOID):
        diameter = 2 * (size[:1].repeat(3) if kind == _SPHERE else size)
        return [("spheres", {"pose": pose, "size": _vec(diameter), "color": color})]
    if kind in (_CYLINDER, _CAPSULE):
        r, half = float(size[0]), float(size[1])
        body = {"pose": pose, "size": _vec(np.array([2 * r, 2 * r, 2 * half])), "color": color}
        out: list[tuple[str, dict[str, Any]]] = [
            ("cylinders", {**body, "bottom_scale": 1.0, "top_scale": 1.0})
        ]
        if kind == _CAPSULE:
            for end in (-half, half):
                cap = {"pose": _along_z(pose, end), "size": _vec(np.full(3, 2 * r)), "color": color}
                out.append(("spheres", cap))
        return out
    return []  # planes and height fields


def _mesh_glb(model: mujoco.MjModel, mesh: int, rgba: np.ndarray) -> bytes:
    """The compiled mesh as GLB; vertices are split where faces give them different
    normals, so the shading matches MuJoCo's."""
    va, fa, na = model.mesh_vertadr[mesh], model.mesh_faceadr[mesh], model.mesh_normaladr[mesh]
    vert = model.mesh_vert[va : va + model.mesh_vertnum[mesh]]
    normal = model.mesh_normal[na : na + model.mesh_normalnum[mesh]]
    face = model.mesh_face[fa : fa + model.mesh_facenum[mesh]]
    face_normal = model.mesh_facenormal[fa : fa + model.mesh_facenum[mesh]]
    n_normals = max(len(normal), 1)
    pairs = face.ravel().astype(np.int64) * n_normals + face_normal.ravel()  # (vertex, normal)
    unique, inverse = np.unique(pairs, return_inverse=True)
    normals = normal[unique % n_normals]
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    return gltf.pack_glb(vert[unique // n_normals], normals, inverse.reshape(-1, 3), rgba)


def _vec(v: np.ndarray) -> dict[str, float]:
    return dict(zip("xyz", map(float, v), strict=True))


def _along_z(pose: dict, offset: float) -> dict:
    """`pose` moved by `offset` m along its own z axis."""
    q = pose["orientation"]
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    p = np.array([pose["position"][k] for k in "xyz"]) + offset * axis
    return {"position": _vec(p), "orientation": q}
