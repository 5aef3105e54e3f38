"""Forward kinematics of the Allegro drivers' URDFs (data/allegro_urdf_joints.json).

Independent of the studio's code on purpose: it reads the URDF joints (origin xyz/rpy in
the parent link, axis in the joint frame) and composes them as robot_state_publisher
does, so the tests can publish /tf exactly as the real drivers would and check the
presets against the URDFs.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data" / "allegro_urdf_joints.json"


@cache
def urdf(preset: str) -> dict:
    """The joints of a driver's URDF: {"joints": [{name, type, parent, child, xyz, rpy,
    axis, limit}, ...], "repo", "commit", "path"}."""
    return json.loads(DATA.read_text())[preset]


def rot_rpy(rpy) -> np.ndarray:
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def rot_axis(axis, angle: float) -> np.ndarray:
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    t = np.trace(R)
    if t > 0:
        s = 2 * np.sqrt(t + 1)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * np.sqrt(1 + R[i, i] - R[j, j] - R[k, k])
        v = np.zeros(3)
        v[i] = 0.25 * s
        v[j] = (R[j, i] + R[i, j]) / s
        v[k] = (R[k, i] + R[i, k]) / s
        q = [(R[k, j] - R[j, k]) / s, *v]
    q = np.array(q)
    return q / np.linalg.norm(q)


def joint_transform(joint: dict, q: float) -> tuple[np.ndarray, np.ndarray]:
    """The child link's pose in the parent link: origin, then the rotation about the axis."""
    R = rot_rpy(joint["rpy"])
    if joint["type"] == "revolute":
        R = R @ rot_axis(joint["axis"], q)
    return R, np.array(joint["xyz"], float)


def edges(
    preset: str, q_by_name: dict[str, float]
) -> list[tuple[str, str, np.ndarray, np.ndarray, bool]]:
    """(parent, child, pos, quat wxyz, static) per URDF joint at the given angles."""
    out = []
    for j in urdf(preset)["joints"]:
        R, p = joint_transform(j, q_by_name.get(j["name"], 0.0))
        out.append((j["parent"], j["child"], p, quat_wxyz(R), j["type"] == "fixed"))
    return out


def link_in(
    preset: str, q_by_name: dict[str, float], link: str, root: str
) -> tuple[np.ndarray, np.ndarray]:
    """Pose (R, p) of `link` in the frame of `root` (an ancestor of it)."""
    by_child = {j["child"]: j for j in urdf(preset)["joints"]}
    R, p = np.eye(3), np.zeros(3)
    while link != root:
        j = by_child[link]
        R_j, p_j = joint_transform(j, q_by_name.get(j["name"], 0.0))
        R, p = R_j @ R, R_j @ p + p_j
        link = j["parent"]
    return R, p
