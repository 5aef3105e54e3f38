"""reorient_smiley: the index finger rolls a block a quarter turn so its smiley face is up.

The block (a weighted 3 cm cube, 50 g) lies on a rubber mat with the smiley on the face
pointing away from the palm (+x). The finger presses on the top 8-11 mm from the near
edge and pulls towards the palm: friction at the fingertip rolls the block over its
near bottom edge (the mat's friction, 0.9, keeps that edge from sliding), and once the
block's centre passes over the edge (45 deg) it falls onto its former near face, smiley
up. Friction from pressing is the only thing that turns the block: a fingertip that
follows the top without pressing slips off it.

Success: the smiley points up (its normal within 25 deg of +z) and the block lies flat
on the mat. Partial: the block turned over (its initial top face tilted > 65 deg) but
does not lie smiley up. Failure: the block did not turn over.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforce_core.tasks.base import Outcome, Task, TaskInfo, Waypoint
from dexforce_core.tasks.kit import STIFF, TIP_RADIUS, set_free_pose, yaw_of_quat, yaw_quat_deg
from dexforce_core.tasks.registry import register
from dexforce_core.tasks.rolling import roll_waypoints
from dexforce_core.transforms import mat_from_quat

HALF = 0.015  # m, half edge of the cube
MASS = 0.05  # kg
MAT = 0.002  # m, thickness of the rubber mat under the block
FACE_TOL_DEG = 25.0
TURNED_DEG = 65.0  # the initial top face tilted this far: the block turned over
ROLL_FOLLOW_DEG = 50.0  # the finger follows the roll this far, past the balance point (45 deg)
REST_HEIGHT_TOL = 0.004  # m: the centre this close to HALF above the mat: lying on a face


@register
class ReorientSmiley(Task):
    info = TaskInfo(
        name="reorient_smiley",
        fingers=("ff",),
        description="Press on a block and pull it towards the palm so it rolls over, smiley up.",
        success="smiley face up (normal within 25 deg of +z), block lying flat on the mat",
        partial="block turned over (initial top face tilted > 65 deg) but not lying smiley up",
        duration_s=5.0,
    )
    object_names = ("smiley",)

    def build(self, spec: mujoco.MjSpec, variant: str) -> None:
        # A rubber mat (friction 0.9, MuJoCo takes the larger of two frictions) holds the
        # block's bottom edge so that it pivots instead of sliding.
        spec.add_material(name="mat", rgba=[0.2, 0.2, 0.22, 1])
        spec.worldbody.add_geom(
            name="mat",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.05, 0.04, MAT / 2],
            pos=[0.06, 0.05, MAT / 2],
            material="mat",
            friction=[0.9, 0.005, 0.0001],
            **STIFF,
        )
        block = spec.worldbody.add_body(name="smiley", pos=[0.08, 0.05, MAT + HALF])
        block.add_freejoint(name="smiley")
        spec.add_material(name="smiley_block", rgba=[0.25, 0.45, 0.85, 1])
        block.add_geom(
            name="smiley",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[HALF] * 3,
            mass=MASS,
            material="smiley_block",
            friction=[0.5, 0.005, 0.0001],
            **STIFF,
        )
        # The face (visual only): a yellow disc with two eyes on the block's +x face.
        face = dict(contype=0, conaffinity=0, group=1)
        block.add_geom(
            name="smiley_face",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.012, 0.0005, 0],
            pos=[HALF, 0, 0],
            quat=[0.7071068, 0, 0.7071068, 0],
            rgba=[1, 0.85, 0.1, 1],
            **face,
        )
        for y in (-0.004, 0.004):
            block.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[0.0015, 0, 0],
                pos=[HALF + 0.0005, y, 0.004],
                rgba=[0.1, 0.1, 0.1, 1],
                **face,
            )

    def sample(self, rng: np.random.Generator, variant: str) -> dict:
        x = float(rng.uniform(0.078, 0.088))
        y = float(rng.uniform(0.045, 0.055))
        yaw = float(rng.uniform(-8.0, 8.0))
        return {"block_xy": [x, y], "yaw_deg": yaw}

    def init_from_pose(self, pos_w: np.ndarray, quat_w: np.ndarray, variant: str) -> dict:
        return {
            "block_xy": [float(pos_w[0]), float(pos_w[1])],
            "yaw_deg": float(np.degrees(yaw_of_quat(quat_w))),
        }

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> None:
        x, y = init["block_xy"]
        set_free_pose(model, data, "smiley", [x, y, MAT + HALF], yaw_quat_deg(init["yaw_deg"]))

    def outcome(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> Outcome:
        body = model.body("smiley").id
        up = mat_from_quat(data.xquat[body])[2]  # world +z in block axes
        smiley_tilt = np.degrees(np.arccos(np.clip(up[0], -1, 1)))  # the smiley is on block +x
        top_tilt = np.degrees(np.arccos(np.clip(up[2], -1, 1)))
        flat = abs(data.xpos[body][2] - MAT - HALF) < REST_HEIGHT_TOL
        if smiley_tilt <= FACE_TOL_DEG and flat:
            return Outcome("success", f"smiley up ({smiley_tilt:.0f} deg from vertical)")
        if top_tilt > TURNED_DEG:
            k = int(np.argmax(np.abs(up)))
            face = f"{'+-'[int(up[k] < 0)]}{'xyz'[k]}"
            why = "does not lie flat" if face == "+x" else f"face {face} is up, not the smiley"
            return Outcome("partial", f"block turned over but {why}")
        return Outcome("failure", f"block not turned over (top face tilted {top_tilt:.0f} deg)")

    def script(self, init: dict, tips0: np.ndarray, rng: np.random.Generator) -> list[Waypoint]:
        x, y = init["block_xy"]
        yaw = np.radians(init["yaw_deg"])
        back = -np.array([np.cos(yaw), np.sin(yaw), 0.0])  # the block's -x: towards the palm
        pivot = np.array([x, y, MAT]) + back * HALF
        d = float(rng.uniform(0.008, 0.011))  # contact, m from the near edge
        press = float(rng.uniform(0.0023, 0.0029))  # m into the top
        return roll_waypoints(
            tips0,
            pivot,
            back,
            d,
            2 * HALF + TIP_RADIUS - press,
            pull=0.0,
            creep=TIP_RADIUS,
            follow=np.radians(ROLL_FOLLOW_DEG),
            t_roll=float(rng.uniform(1.4, 1.8)),
            duration=self.info.duration_s,
        )
