"""flip_box: the index finger tips a standing box over onto its back, pivoting on a step.

The box (2.5 x 3.5 x 4.5 cm, 50 g; 150 g in the `heavy` variant, the paper's OOD case)
stands on a smooth acrylic plate (friction 0.2) with its near face against a 3 mm step
(a fixed, rubber-topped ledge towards the palm). The finger presses on the top 4-6 mm
from the step and pulls towards the palm: friction at the fingertip turns the box about
the step's edge, which stops its foot from sliding, and once the box's centre passes
over the edge (~33 deg) it falls onto its former near face. The environment does what
the finger cannot: on the plate alone the box would slide rather than tip, and a
fingertip that follows the top without pressing slips off it. A heavier box needs
proportionally more friction, so more press and pull.

Success: the box lies on its back (its former far face up, within 25 deg; it may rest
across the step's edge). Partial: the box fell over (tilted > 45 deg) but not onto its
back. Failure: the box still stands.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforce_core.tasks.base import Outcome, Task, TaskInfo, Waypoint
from dexforce_core.tasks.kit import STIFF, TIP_RADIUS, set_free_pose, yaw_of_quat, yaw_quat_deg
from dexforce_core.tasks.registry import register
from dexforce_core.tasks.rolling import roll_waypoints
from dexforce_core.transforms import mat_from_quat

SIZE = (0.0125, 0.0175, 0.0225)  # m, half extents: deep (x), wide (y), tall (z)
MASS = {"default": 0.05, "heavy": 0.15}  # kg
STEP_X = 0.06  # m, the step's far edge; the step spans towards the palm
STEP_H = 0.003  # m, above the plate
PLATE = 0.002  # m, thickness of the acrylic plate the box stands on
SMOOTH = [0.2, 0.005, 0.0001]  # plate and box; MuJoCo takes the larger of two frictions
RUBBER = [1.0, 0.005, 0.0001]  # the step's top
BACK_TOL_DEG = 25.0
FALLEN_DEG = 45.0
ROLL_FOLLOW_DEG = 40.0  # the finger follows the tip this far, past the balance point
TIP_CREEP = 2 * TIP_RADIUS  # m/rad: the finger also pitches as it is drawn back (measured)


@register
class FlipBox(Task):
    info = TaskInfo(
        name="flip_box",
        fingers=("ff",),
        description="Press on a standing box and pull it towards the palm: it tips over a step's "
        "edge onto its back.",
        success="box lies on its back (former far face up within 25 deg)",
        partial="box fell over (tilted > 45 deg) but not onto its back",
        variants=("default", "heavy"),
        duration_s=5.0,
    )
    object_names = ("box",)

    def build(self, spec: mujoco.MjSpec, variant: str) -> None:
        world = spec.worldbody
        box_geom = mujoco.mjtGeom.mjGEOM_BOX
        spec.add_material(name="plate", rgba=[0.75, 0.85, 0.9, 1])
        world.add_geom(
            name="plate",
            type=box_geom,
            size=[0.03, 0.05, PLATE / 2],
            pos=[STEP_X + 0.03, 0.05, PLATE / 2],
            material="plate",
            friction=SMOOTH,
            **STIFF,
        )
        spec.add_material(name="step", rgba=[0.55, 0.45, 0.35, 1])
        top = PLATE + STEP_H
        world.add_geom(
            name="step",
            type=box_geom,
            size=[0.035, 0.05, top / 2],
            pos=[STEP_X - 0.035, 0.05, top / 2],
            material="step",
            friction=RUBBER,
            **STIFF,
        )
        box = world.add_body(name="box", pos=[STEP_X + SIZE[0], 0.05, PLATE + SIZE[2]])
        box.add_freejoint(name="box")
        spec.add_material(name="box", rgba=[0.2, 0.6, 0.35, 1])
        box.add_geom(
            name="box",
            type=box_geom,
            size=list(SIZE),
            mass=MASS[variant],
            material="box",
            friction=SMOOTH,
            **STIFF,
        )

    def sample(self, rng: np.random.Generator, variant: str) -> dict:
        gap = float(rng.uniform(0.0, 0.002))  # m between the box and the step
        y = float(rng.uniform(0.04, 0.06))
        yaw = float(rng.uniform(-5.0, 5.0))
        return {"box_xy": [STEP_X + SIZE[0] + gap, y], "yaw_deg": yaw, "mass_kg": MASS[variant]}

    def init_from_pose(self, pos_w: np.ndarray, quat_w: np.ndarray, variant: str) -> dict:
        return {
            "box_xy": [float(pos_w[0]), float(pos_w[1])],
            "yaw_deg": float(np.degrees(yaw_of_quat(quat_w))),
            "mass_kg": MASS[variant],
        }

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> None:
        x, y = init["box_xy"]
        set_free_pose(model, data, "box", [x, y, PLATE + SIZE[2]], yaw_quat_deg(init["yaw_deg"]))

    def outcome(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> Outcome:
        up = mat_from_quat(data.xquat[model.body("box").id])[2]  # world +z in box axes
        back_tilt = np.degrees(np.arccos(np.clip(up[0], -1, 1)))  # former far face vs up
        stand_tilt = np.degrees(np.arccos(np.clip(up[2], -1, 1)))
        if back_tilt <= BACK_TOL_DEG:
            return Outcome("success", f"box on its back ({back_tilt:.0f} deg)")
        if stand_tilt > FALLEN_DEG:
            return Outcome("partial", f"box fell over but not onto its back ({back_tilt:.0f} deg)")
        return Outcome("failure", f"box still stands (tilted {stand_tilt:.0f} deg)")

    def script(self, init: dict, tips0: np.ndarray, rng: np.random.Generator) -> list[Waypoint]:
        x, y = init["box_xy"]
        yaw = np.radians(init["yaw_deg"])
        back = -np.array([np.cos(yaw), np.sin(yaw), 0.0])  # towards the palm
        pivot = np.array([STEP_X, y, PLATE + STEP_H])
        grip = np.sqrt(init["mass_kg"] / MASS["default"])  # a heavier box: press and pull harder
        d = x - SIZE[0] - STEP_X + float(rng.uniform(0.004, 0.006))  # m from the step's edge
        press = float(rng.uniform(0.0018, 0.0024)) * grip  # m into the top
        return roll_waypoints(
            tips0,
            pivot,
            back,
            d,
            2 * SIZE[2] - STEP_H + TIP_RADIUS - press,
            pull=float(rng.uniform(0.001, 0.0014)) * grip,
            creep=TIP_CREEP,
            follow=np.radians(ROLL_FOLLOW_DEG),
            t_roll=float(rng.uniform(1.3, 1.6)),
            duration=self.info.duration_s,
        )
