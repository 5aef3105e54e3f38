"""grasp_battery: pinch an AA battery lying on the table by its ends and lift it.

The battery (AA: 14.5 mm diameter, 50.5 mm long, 23 g) lies along x (yaw +-9 deg). The
fingertips (12 mm radius) cannot reach its equator from the sides without touching
the table, and a side pinch above the equator wedges it down and rolls it away, so the
operator pinches its flat metal end caps (friction 0.5): the squeeze is horizontal and
only friction lifts the battery, which needs about 0.25 N per finger. Without
squeezing, the fingers slide up the end caps and the battery stays on the table.
Success: the battery's centre ends >= 15 mm above its resting height, touching both
fingertips. Partial: it moved >= 5 mm or tilted >= 10 deg but was not lifted and held
(or was lifted and dropped). Failure: otherwise.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforce_core.tasks.base import Outcome, Task, TaskInfo, Waypoint
from dexforce_core.tasks.kit import (
    STIFF,
    TIP_RADIUS,
    set_free_pose,
    touching_fingers,
    yaw_of_quat,
    yaw_quat,
)
from dexforce_core.tasks.registry import register
from dexforce_core.transforms import mat_from_quat

RADIUS = 0.00725  # m
HALF_LEN = 0.02525  # m, half of the 50.5 mm length
MASS = 0.023  # kg
CAP_HALF = 0.0005  # m, half thickness of the end-cap collision plates
GRASP_Z = TIP_RADIUS + 0.0003  # fingertip-centre height of the pinch, just off the table
LIFT = 0.025  # m the script lifts
LIFT_MIN = 0.015  # m above rest that counts as lifted
MOVED_MIN = 0.005
TILT_MIN_DEG = 10.0
HIDDEN = 3  # geom group of collision-only geoms (renderers show groups 0-2)


@register
class GraspBattery(Task):
    info = TaskInfo(
        name="grasp_battery",
        fingers=("ff", "th"),
        description="Pinch an AA battery lying on the table by its ends with thumb and index "
        "and lift it 2.5 cm.",
        success="battery centre >= 15 mm above rest at the end, touching both fingertips",
        partial="battery moved >= 5 mm or tilted >= 10 deg but was not lifted and held",
        image_size=256,
        duration_s=4.5,
    )
    object_names = ("battery",)
    posture = np.array([0.04, 0.45, 1.2, 1.0] + [0, 0.15, 0.3, 0.3] * 2 + [1.25, 0.0, 0.3, 1.4])

    def build(self, spec: mujoco.MjSpec, variant: str) -> None:
        body = spec.worldbody.add_body(name="battery", pos=[0.0, 0.05, RADIUS])
        body.add_freejoint(name="battery")
        spec.add_material(name="battery", rgba=[0.15, 0.55, 0.25, 1])
        along_x = [np.sqrt(0.5), 0, np.sqrt(0.5), 0]
        body.add_geom(
            name="battery_visual",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[RADIUS, HALF_LEN, 0],
            quat=along_x,
            material="battery",
            contype=0,
            conaffinity=0,
            mass=0,
        )
        # Collision: a capsule for the can's round side (stable on the table) and two
        # square plates flush with the flat metal end caps, where the fingertips pinch.
        contact = dict(**STIFF, priority=1, group=HIDDEN)
        body.add_geom(
            name="battery_can",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[RADIUS, HALF_LEN - RADIUS - 2 * CAP_HALF, 0],
            quat=along_x,
            mass=MASS,
            friction=[0.8, 0.005, 0.0001],
            **contact,
        )
        for side in (-1, 1):
            body.add_geom(
                name=f"battery_end{'pn'[side > 0]}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[CAP_HALF, 0.9 * RADIUS, 0.9 * RADIUS],
                pos=[side * (HALF_LEN - CAP_HALF), 0, 0],
                mass=0,
                friction=[0.5, 0.005, 0.0001],
                **contact,
            )

    def sample(self, rng: np.random.Generator, variant: str) -> dict:
        return {
            "battery_xy": [float(rng.uniform(0.0, 0.015)), float(rng.uniform(0.04, 0.06))],
            "yaw": float(rng.uniform(-0.15, 0.15)),
        }

    def init_from_pose(self, pos_w: np.ndarray, quat_w: np.ndarray, variant: str) -> dict:
        return {"battery_xy": [float(pos_w[0]), float(pos_w[1])], "yaw": yaw_of_quat(quat_w)}

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> None:
        x, y = init["battery_xy"]
        set_free_pose(model, data, "battery", [x, y, RADIUS], yaw_quat(init["yaw"]))

    def outcome(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> Outcome:
        body = model.body("battery").id
        pos = data.xpos[body]
        lifted = pos[2] - RADIUS
        axis = mat_from_quat(data.xquat[body])[:, 0]
        tilt = np.degrees(np.arcsin(np.clip(abs(axis[2]), 0, 1)))
        moved = np.linalg.norm(pos[:2] - np.asarray(init["battery_xy"]))
        if lifted >= LIFT_MIN and touching_fingers(model, data, body) == {"ff", "th"}:
            return Outcome("success", f"battery lifted {lifted * 1000:.0f} mm and held")
        if lifted >= LIFT_MIN or moved >= MOVED_MIN or tilt >= TILT_MIN_DEG:
            return Outcome(
                "partial",
                f"battery not held up: lifted {lifted * 1000:.0f} mm, moved "
                f"{moved * 1000:.0f} mm, tilt {tilt:.0f} deg",
            )
        return Outcome(
            "failure",
            f"battery not moved (lifted {lifted * 1000:.0f} mm, moved {moved * 1000:.0f} mm)",
        )

    def script(self, init: dict, tips0: np.ndarray, rng: np.random.Generator) -> list[Waypoint]:
        x, y = init["battery_xy"]
        yaw = init["yaw"]
        axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        reach = HALF_LEN + TIP_RADIUS  # battery centre to a fingertip centre touching an end
        squeeze = float(rng.uniform(0.0018, 0.0024))  # m past the surface: ~1.5-2 N with the grip
        dy = float(rng.uniform(-0.002, 0.002))
        centre = np.array([x, y + dy, GRASP_Z])
        up = np.array([0.0, 0.0, 1.0])
        sides = np.stack([axis, -axis])  # index on the +x end, thumb on the -x end
        touch = centre + reach * sides
        press = centre + (reach - squeeze) * sides
        open_ = touch + 0.012 * sides
        return [
            Waypoint(0.0, tips0),
            Waypoint(0.8, open_ + up * 0.02),
            Waypoint(1.3, open_),
            Waypoint(1.8, press),
            Waypoint(2.1, press),
            Waypoint(3.3, press + up * LIFT),
            Waypoint(4.5, press + up * LIFT),
        ]
