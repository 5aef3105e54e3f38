"""slide_cube: the index finger presses on a cube and slides it along the table into a goal.

The cube (a weighted block, 3.5 x 3.5 x 2 cm, 120 g) moves only through friction at the
fingertip, so the finger must press: without normal force it slips over the top. The
table's friction (0.4) resists.
Success: the cube's centre ends within +-8 mm (along x) of the goal, 3 cm towards the
palm from its start, still upright (tilt < 20 deg). Partial: it moved >= 1 cm towards
the goal but missed it. Failure: otherwise.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforce_core.tasks.base import Outcome, Task, TaskInfo, Waypoint
from dexforce_core.tasks.kit import STIFF, TIP_RADIUS, set_free_pose
from dexforce_core.tasks.registry import register
from dexforce_core.transforms import mat_from_quat

HALF = 0.0175  # m, half width
HALF_H = 0.01  # m, half height
SLIDE = 0.03  # m towards the palm (-x)
GOAL_TOL = 0.008
TILT_MAX_DEG = 20.0


@register
class SlideCube(Task):
    info = TaskInfo(
        name="slide_cube",
        fingers=("ff",),
        description="Press on a cube with the index finger and slide it 3 cm into the goal.",
        success="cube centre within 8 mm of the goal along x, upright (tilt < 20 deg)",
        partial="cube moved >= 1 cm towards the goal but missed it",
        duration_s=5.0,
    )
    object_names = ("cube",)

    def build(self, spec: mujoco.MjSpec, variant: str) -> None:
        cube = spec.worldbody.add_body(name="cube", pos=[0.085, 0.05, HALF_H])
        cube.add_freejoint(name="cube")
        spec.add_material(name="cube", rgba=[0.85, 0.35, 0.2, 1])
        cube.add_geom(
            name="cube",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[HALF, HALF, HALF_H],
            mass=0.12,
            material="cube",
            friction=[0.4, 0.005, 0.0001],
            **STIFF,
        )
        spec.worldbody.add_geom(
            name="goal",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[GOAL_TOL + HALF, HALF + 0.004, 0.0005],
            pos=[0.055, 0.05, 0.0005],
            rgba=[0.9, 0.1, 0.1, 0.5],
            contype=0,
            conaffinity=0,
        )

    def sample(self, rng: np.random.Generator, variant: str) -> dict:
        x = float(rng.uniform(0.08, 0.095))
        y = float(rng.uniform(0.04, 0.06))
        return {"cube_xy": [x, y], "goal_x": x - SLIDE}

    def init_from_pose(self, pos_w: np.ndarray, quat_w: np.ndarray, variant: str) -> dict:
        x, y = float(pos_w[0]), float(pos_w[1])
        return {"cube_xy": [x, y], "goal_x": x - SLIDE}

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> None:
        x, y = init["cube_xy"]
        set_free_pose(model, data, "cube", [x, y, HALF_H])
        model.geom_pos[model.geom("goal").id][:2] = [init["goal_x"], y]

    def goal(self, init: dict) -> np.ndarray:
        return np.array([init["goal_x"], init["cube_xy"][1], 0.0])

    def outcome(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> Outcome:
        body = model.body("cube").id
        pos, quat = data.xpos[body], data.xquat[body]
        tilt = np.degrees(np.arccos(np.clip(mat_from_quat(quat)[2, 2], -1, 1)))
        moved = init["cube_xy"][0] - pos[0]
        miss = pos[0] - init["goal_x"]
        if tilt > TILT_MAX_DEG:
            return Outcome("failure", f"cube tipped over ({tilt:.0f} deg)")
        if abs(miss) <= GOAL_TOL:
            return Outcome("success", f"cube in the goal ({miss * 1000:+.1f} mm)")
        if moved >= 0.01:
            return Outcome(
                "partial",
                f"cube moved {moved * 1000:.0f} mm but missed the goal by {miss * 1000:+.1f} mm",
            )
        return Outcome(
            "failure", f"cube moved {moved * 1000:.0f} mm (finger slipped or never pushed)"
        )

    def script(self, init: dict, tips0: np.ndarray, rng: np.random.Generator) -> list[Waypoint]:
        x, y = init["cube_xy"]
        top = 2 * HALF_H + TIP_RADIUS  # fingertip-centre height when touching the top
        press = float(rng.uniform(0.0018, 0.0024))  # m past the surface: ~1.5-2 N with the grip
        dx = float(rng.uniform(-0.002, 0.002))
        start = np.array([x + 0.004 + dx, y, top])
        end = start - np.array([SLIDE + 0.004, 0.0, 0.0])
        return [
            Waypoint(0.0, tips0[0]),
            Waypoint(0.8, start + [0, 0, 0.015]),
            Waypoint(1.3, start - [0, 0, press]),
            Waypoint(3.5, end - [0, 0, press]),
            Waypoint(3.9, end + [0, 0, 0.02]),
            Waypoint(5.0, end + [0, 0, 0.02]),
        ]
