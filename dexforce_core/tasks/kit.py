"""What the task modules share: fingertip size, contact parameters, state access.

Task modules import from here and from `tasks.rolling`, never from one another.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from dexforce_core.hand import TIP_RADIUS_M
from dexforce_core.hand.scene import CONTACT_SOLIMP, CONTACT_SOLREF
from dexforce_core.transforms import quat_axis_angle

TIP_RADIUS = TIP_RADIUS_M
"""m: a fingertip centre touching a surface is this far from it (scripts plan with it)."""

STIFF = {"solref": list(CONTACT_SOLREF), "solimp": list(CONTACT_SOLIMP)}
"""Geom keyword arguments for the hand scene's stiff, little-penetrating contacts."""


def qpos_adr(model: mujoco.MjModel, joint: str) -> int:
    """The `qpos` address of the named joint (its first coordinate)."""
    return int(model.jnt_qposadr[model.joint(joint).id])


def joint_value(model: mujoco.MjModel, data: mujoco.MjData, joint: str) -> float:
    """The position of a hinge or slide joint, rad or m."""
    return float(data.qpos[qpos_adr(model, joint)])


def set_joint(model: mujoco.MjModel, data: mujoco.MjData, joint: str, value: float) -> None:
    """Set a hinge or slide joint's position, rad or m."""
    data.qpos[qpos_adr(model, joint)] = value


def set_free_pose(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    joint: str,
    pos: ArrayLike,
    quat: ArrayLike = (1.0, 0.0, 0.0, 0.0),
) -> None:
    """Place a free joint's body at `pos` (m, world) with orientation `quat` (wxyz)."""
    adr = qpos_adr(model, joint)
    data.qpos[adr : adr + 3] = pos
    data.qpos[adr + 3 : adr + 7] = quat


def yaw_quat(yaw_rad: float) -> np.ndarray:
    """wxyz quaternion of a rotation by `yaw_rad` about the world's +z."""
    half = yaw_rad / 2
    return np.array([np.cos(half), 0.0, 0.0, np.sin(half)])


def yaw_of_quat(quat: ArrayLike) -> float:
    """Rotation about the world's +z (rad) of a wxyz quaternion (its heading)."""
    w, x, y, z = np.asarray(quat, dtype=np.float64)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def yaw_quat_deg(yaw_deg: float) -> np.ndarray:
    """wxyz quaternion of a rotation by `yaw_deg` degrees about the world's +z."""
    return quat_axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(yaw_deg))


def touching_fingers(
    model: mujoco.MjModel, data: mujoco.MjData, body: int, fingers: Sequence[str] = ("ff", "th")
) -> set[str]:
    """The fingers among `fingers` whose fingertip touches `body` now."""
    tips = {model.body(f"{f}_tip").id: f for f in fingers}
    out = set()
    for c in data.contact[: data.ncon]:
        b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
        if body in (b1, b2):
            other = b2 if b1 == body else b1
            if other in tips:
                out.add(tips[other])
    return out
