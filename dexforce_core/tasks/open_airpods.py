"""open_airpods: hold an earbud case down with the thumb and flip its lid open with the index.

The case (AirPods-like: 46.4 x 50 x 21.4 mm, 45 g, plastic) lies on its front face with
the hinge on top; its lid is the 13.4 mm end away from the palm, with a 4 mm lip along
its top edge, and swings up about the hinge towards the palm. An over-centre spring in
the hinge (a zero-length tendon spring between case and lid) closes the lid with up to
4 mN m below its toggle and holds it open against its stop at 110 deg beyond; with the
lid's weight (about 1 mN m, closing) the lid tips open past about 81 deg. The index
comes in level from beyond, hooks the lip from below and beyond and pushes it up and
over to 100 deg; the push also pulls the case towards the palm along the table
(plastic on the table, friction 0.4), so the thumb must press the case down, leaning a
little towards the lid, and hold it through its rubber pad (friction 1). With the
index's forces but only the thumb's observed positions, the case slides back about
3 mm under the index's pull and the lid rises about 30 deg and falls shut (the paper's
partial outcome); replaying only the observed positions of both, the lip slips off the
index and the lid does not open.
A hidden pointer (a hinge the lid can push open but not pull back) records the largest
opening.
Success: the lid ends open (>= 80 deg) with the case flat (tilt < 20 deg).
Partial: the lid was opened >= 15 deg but fell closed (or the case tipped over).
Failure: otherwise.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from dexforce_core.hand import HandCfg
from dexforce_core.tasks.base import Outcome, Task, TaskInfo, Waypoint
from dexforce_core.tasks.kit import (
    STIFF,
    TIP_RADIUS,
    joint_value,
    set_free_pose,
    set_joint,
    yaw_of_quat,
    yaw_quat,
)
from dexforce_core.tasks.registry import register
from dexforce_core.transforms import mat_from_quat

BODY_L, LID_L = 0.033, 0.0134  # m, along the case's x (towards the lid)
HALF_W, HEIGHT = 0.025, 0.0214  # m
LIP_L, LIP_T, LIP_HALF_W = 0.004, 0.002, 0.006  # m: out of the lid's end, thick, half wide
BODY_MASS, LID_MASS = 0.035, 0.010  # kg
LID_GAP = 0.0005  # m, the closed lid's underside above the table
LID_OPEN_MAX = np.radians(110.0)
SPRING_TORQUE = 0.004  # N m, peak of the over-centre spring
SPRING_ARM = 0.008  # m, case anchor below the hinge and lid anchor from it
SPRING_ANGLE = np.radians(25.0)  # lid anchor above the lid's top face: the spring toggles at 65 deg
OPEN_DEG, OPENED_DEG, TILT_MAX_DEG = 80.0, 15.0, 20.0
CASE_FRICTION = 0.4  # plastic (on the rubber fingertips the larger, theirs, applies)
CASE_TABLE_FRICTION = 0.4  # plastic on the table
HINGE = np.array([BODY_L / 2, 0.0, HEIGHT])  # case frame: origin at the body's bottom centre
CASE_XY = (0.0, 0.047)  # m, mean position; the lid points along +x
LIP_BETA = np.radians(-35.0)  # lid frame: index centre below and beyond the lip's edge
PUSH_DEG = 100.0  # how far the index pushes the lid
APPROACH_X = 0.003  # m, beyond the hook point before moving in
HOLD_X = -0.012  # m, case frame: where the thumb presses (near the back: its tip, not its side)
HOLD_SQUEEZE = 2.6  # the thumb's press, relative to the index's push
# m, case frame: the thumb presses down and a little towards the lid. A straight-down
# press leaves the thumb's pad pushing the case back (towards the palm) at its top
# edge, which tips the case's front up about its back edge and lifts the lip off the
# index; leaning into the case cancels that and resists the index's pull.
HOLD_DX = 0.003


@register
class OpenAirpods(Task):
    info = TaskInfo(
        name="open_airpods",
        fingers=("ff", "th"),
        description="Hold an earbud case down with the thumb and flip its spring-loaded lid "
        "open with the index.",
        success="lid open (>= 80 deg, past its tipping angle) at the end, case flat",
        partial="lid opened >= 15 deg but fell closed, or the case tipped over",
        duration_s=5.5,
    )
    object_names = ("case", "lid")  # the lid on /tf too, so viewers show it open
    hand_cfg = HandCfg(palm_pos=(0.0, 0.0, 0.105))  # 10 mm lower: the index reaches the lid's arc
    # The thumb rests 6 mm above its press point (lower, it would touch the case and
    # push it while the scene settles).
    posture = np.array([0.0, 0.3, 1.0, 0.8] + [0, 0.15, 0.3, 0.3] * 2 + [1.25, -0.1, 0.5, 1.4])

    def build(self, spec: mujoco.MjSpec, variant: str) -> None:
        spec.add_material(name="case", rgba=[0.95, 0.95, 0.95, 1])
        case = spec.worldbody.add_body(name="case", pos=[*CASE_XY, 0])
        case.add_freejoint(name="case")
        case.add_geom(
            name="case_body",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[BODY_L / 2, HALF_W, HEIGHT / 2],
            pos=[0, 0, HEIGHT / 2],
            mass=BODY_MASS,
            material="case",
            friction=[CASE_FRICTION, 0.005, 0.0001],  # against the fingertips: their rubber
            **STIFF,
        )
        if self.hand_cfg.table:
            # Plastic on the table: an explicit pair sets its friction (the default
            # rule, the larger of the two geoms', would also apply to the fingertips).
            spec.add_exclude(bodyname1="case", bodyname2="world")
            spec.add_pair(
                geomname1="case_body",
                geomname2="table",
                condim=3,
                friction=[CASE_TABLE_FRICTION, CASE_TABLE_FRICTION, 0.005, 0.0001, 0.0001],
                solref=STIFF["solref"],
                solimp=STIFF["solimp"],
            )
        lid = case.add_body(name="lid", pos=HINGE)
        # Axis -y: a positive angle lifts the lid's far (+x) end.
        lid.add_joint(
            name="lid",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, -1, 0],
            range=[0, LID_OPEN_MAX],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=2e-5,
            solref_limit=STIFF["solref"],  # the default limit lets the spring sink the lid 5 deg
        )
        half_h = (HEIGHT - LID_GAP) / 2
        lid.add_geom(
            name="lid",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[LID_L / 2, HALF_W, half_h],
            pos=[LID_L / 2, 0, -half_h],
            mass=LID_MASS,
            material="case",
            friction=[0.5, 0.005, 0.0001],
            **STIFF,
        )
        lid.add_geom(
            name="lid_lip",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[LIP_L / 2, LIP_HALF_W, LIP_T / 2],
            pos=[LID_L + LIP_L / 2, 0, -LIP_T / 2],
            mass=0.0005,
            material="case",
            friction=[0.5, 0.005, 0.0001],
            **STIFF,
        )
        self._build_spring(spec, case, lid)
        self._build_pointer(spec, case)

    def _build_spring(self, spec: mujoco.MjSpec, case: mujoco.MjsBody, lid: mujoco.MjsBody) -> None:
        """Zero-length spring from below the hinge to a lid point: closing torque
        SPRING_TORQUE * cos(angle + SPRING_ANGLE), negative (opening) past the toggle."""
        case.add_site(name="spring_case", pos=HINGE + [0, 0, -SPRING_ARM], group=5)
        anchor = SPRING_ARM * np.array([np.cos(SPRING_ANGLE), 0, np.sin(SPRING_ANGLE)])
        lid.add_site(name="spring_lid", pos=anchor, group=5)
        spring = spec.add_tendon(
            name="lid_spring",
            stiffness=SPRING_TORQUE / SPRING_ARM**2,
            springlength=[0.0, 0.0],
            group=5,  # hidden, like the sites
        )
        spring.wrap_site("spring_case")
        spring.wrap_site("spring_lid")

    def _build_pointer(self, spec: mujoco.MjSpec, case: mujoco.MjsBody) -> None:
        """A max-reading pointer: a weightless hinge coaxial with the lid's that a tendon
        limit lets the lid push open but not pull back."""
        pointer = case.add_body(name="lid_pointer", pos=HINGE, gravcomp=1.0)
        pointer.add_joint(
            name="lid_pointer", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, -1, 0], damping=2e-6
        )
        pointer.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.001, 0, 0],
            mass=1e-4,
            pos=[0.005, 0, 0],
            contype=0,
            conaffinity=0,
            group=5,
        )
        ahead = spec.add_tendon(
            name="lid_pointer_ahead", limited=mujoco.mjtLimited.mjLIMITED_TRUE, range=[0, 10]
        )
        ahead.wrap_joint("lid_pointer", 1.0)
        ahead.wrap_joint("lid", -1.0)

    def sample(self, rng: np.random.Generator, variant: str) -> dict:
        x, y = CASE_XY
        return {
            "case_xy": [
                float(x + rng.uniform(-0.003, 0.003)),
                float(y + rng.uniform(-0.005, 0.005)),
            ],
            "yaw": float(rng.uniform(-0.1, 0.1)),
        }

    def init_from_pose(self, pos_w: np.ndarray, quat_w: np.ndarray, variant: str) -> dict:
        return {"case_xy": [float(pos_w[0]), float(pos_w[1])], "yaw": yaw_of_quat(quat_w)}

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> None:
        x, y = init["case_xy"]
        set_free_pose(model, data, "case", [x, y, 0], yaw_quat(init["yaw"]))
        for joint in ("lid", "lid_pointer"):
            set_joint(model, data, joint, 0.0)

    def outcome(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> Outcome:
        lid = np.degrees(joint_value(model, data, "lid"))
        most = np.degrees(joint_value(model, data, "lid_pointer"))
        R = mat_from_quat(data.xquat[model.body("case").id])
        tilt = np.degrees(np.arccos(np.clip(R[2, 2], -1, 1)))
        if tilt >= TILT_MAX_DEG:
            why = f"case tipped over ({tilt:.0f} deg)"
            return Outcome("partial", why) if most >= OPENED_DEG else Outcome("failure", why)
        if lid >= OPEN_DEG:
            return Outcome("success", f"lid open at {lid:.0f} deg")
        if most >= OPENED_DEG:
            return Outcome(
                "partial", f"lid opened to {most:.0f} deg but fell closed ({lid:.0f} deg)"
            )
        return Outcome("failure", f"lid not opened (at most {most:.0f} deg)")

    def script(self, init: dict, tips0: np.ndarray, rng: np.random.Generator) -> list[Waypoint]:
        """Index: from below and beyond the lid's lip, push its edge up and over to 100
        deg, then let go straight out from under it. Thumb: press the case down
        throughout."""
        squeeze = float(rng.uniform(0.0012, 0.0016))
        frame = _CaseFrame(init)
        edge = np.array([LID_L + LIP_L, -LIP_T])  # lid frame
        out = np.array([np.cos(LIP_BETA), np.sin(LIP_BETA)])
        hook = edge + (TIP_RADIUS - squeeze) * out  # lid frame, pressed into the lip
        # Come in level with the hook point from beyond, clear of the table (its centre
        # is about 1.3 mm higher than the tip's radius): an approach that brushes the table
        # records a press that the force-informed replay turns into a push under the lid.
        index = {
            0.8: frame.lid(0, hook + [APPROACH_X + 0.006, 0.003]),
            1.3: frame.lid(0, hook + [APPROACH_X, 0.0]),
        }
        for k, deg in enumerate(np.linspace(0, PUSH_DEG, 9)):
            index[1.6 + 0.2 * k] = frame.lid(np.radians(deg), hook)
        t_push = max(index)
        # Straight out from under the lip: moving off any other way, it drags the lid back.
        index[t_push + 0.3] = frame.lid(np.radians(PUSH_DEG), edge + (TIP_RADIUS + 0.008) * out)
        index[t_push + 0.6] = index[t_push + 0.3] + frame.world([0.01, 0, 0.005])
        top = np.array([HOLD_X, HEIGHT + TIP_RADIUS])
        press = top + [HOLD_DX, -HOLD_SQUEEZE * squeeze]
        thumb = {
            0.8: frame.case(top + [0, 0.01]),
            1.1: frame.case(top + [0, 0.001]),
            1.4: frame.case(press),
            t_push + 0.6: frame.case(press),
            t_push + 1.0: frame.case(top + [0, 0.015]),
        }
        return _merge(index, thumb, tips0, self.info.duration_s)


class _CaseFrame:
    """World points from the case's frame (x towards the lid, z up, origin at the body's
    bottom centre) and from the lid's (a from the hinge along the closed lid, c up,
    turned by the opening angle)."""

    def __init__(self, init: dict):
        yaw = init["yaw"]
        self.R = np.array(
            [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
        )
        self.origin = np.array([*init["case_xy"], 0.0])

    def world(self, v: Sequence[float] | np.ndarray) -> np.ndarray:
        return self.R @ np.asarray(v, float)

    def case(self, xz: Sequence[float] | np.ndarray) -> np.ndarray:
        return self.origin + self.world([xz[0], 0.0, xz[1]])

    def lid(self, theta: float, ac: Sequence[float] | np.ndarray) -> np.ndarray:
        a, c = ac
        return self.case(
            [
                HINGE[0] + a * np.cos(theta) - c * np.sin(theta),
                HINGE[2] + a * np.sin(theta) + c * np.cos(theta),
            ]
        )


def _merge(index: dict, thumb: dict, tips0: np.ndarray, end: float) -> list[Waypoint]:
    """Waypoints for both fingers from per-finger {t: point} tracks that start at rest:
    each finger's point at the other's times is interpolated linearly on its own track."""

    def track(points: dict, rest: np.ndarray) -> Callable[[float], np.ndarray]:
        ts = np.array([0.0, *sorted(points)])
        ps = np.stack([rest, *(points[t] for t in sorted(points))])
        return lambda t: np.array([np.interp(t, ts, ps[:, i]) for i in range(3)])

    ff, th = track(index, tips0[0]), track(thumb, tips0[1])
    times = sorted({0.0, *index, *thumb, end})
    return [Waypoint(t, np.stack([ff(t), th(t)])) for t in times]
