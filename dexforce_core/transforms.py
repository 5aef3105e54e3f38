"""Small rotation helpers. Quaternions are (w, x, y, z) everywhere in the project."""

from __future__ import annotations

import mujoco
import numpy as np


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of wxyz quaternions, shape (4,)."""
    out = np.empty(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def quat_from_mat(R: np.ndarray) -> np.ndarray:
    """wxyz quaternion of a 3x3 rotation matrix."""
    out = np.empty(4)
    mujoco.mju_mat2Quat(out, np.ascontiguousarray(R, float).ravel())
    return out


def mat_from_quat(q: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix of a wxyz quaternion."""
    out = np.empty(9)
    mujoco.mju_quat2Mat(out, np.asarray(q, float))
    return out.reshape(3, 3)


def quat_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """wxyz quaternion rotating by `angle` (rad) about `axis` (normalised here)."""
    out = np.empty(4)
    mujoco.mju_axisAngle2Quat(out, np.asarray(axis, float) / np.linalg.norm(axis), angle)
    return out


def look_at(
    eye: np.ndarray, target: np.ndarray, up: tuple[float, float, float] = (0.0, 0.0, 1.0)
) -> np.ndarray:
    """Rotation (3x3, columns = frame axes in world) of a MuJoCo camera at `eye` looking at
    `target`: the camera looks along its -z axis with +y up in the image."""
    z = np.asarray(eye, float) - np.asarray(target, float)
    z /= np.linalg.norm(z)
    x = np.cross(np.asarray(up, float), z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)
