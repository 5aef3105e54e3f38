"""Build the studio's hand scene with `mujoco.MjSpec`.

The hand is mounted palm-down over a table whose top is the plane z = 0: fingers point
along +x and curl towards -z, the thumb is on the +y side. Each fingertip gets an F/T
site at its base with `force` and `torque` sensors and a fingertip site at the centre of
the tip capsule's distal hemisphere; a camera fixed to the palm looks at the workspace.

Actuation. Menagerie's position actuators become torque motors (`{j}` names kept,
ctrl = feed-forward torque, N m). The controller's two laws are evaluated by MuJoCo's
actuator pipeline at the physics rate, so no Python runs per physics step:

- Cartesian impedance, 3 actuators per finger (`{f}_imp_x/y/z`): site transmission at
  the fingertip site with the world-fixed `world_ref` site as reference, so the
  actuator length is the fingertip coordinate, its moment arm the Jacobian row and its
  force k_p (x_d - x_c) - k_v xdot_c: the joint torque is exactly J^T F (Eq. 1).
- Joint posture servos (`{j}_hold`) for fingers that are not impedance-controlled.

Gravity compensation (g) goes through the actuators (`actuatorgravcomp`), and every
joint clamps the sum of its actuator torques to the Allegro's limit (`actuatorfrcrange`),
so tau = clip(J^T F + g + tau_ff) as the real hand's motors would deliver it.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from dexforce_core.constants import PHYSICS_TIMESTEP_S
from dexforce_core.hand.allegro import (
    FINGERS,
    JOINT_NAMES,
    SENSOR_OFFSET_M,
    TIP_OFFSET_M,
    TORQUE_LIMIT_NM,
    load_allegro_spec,
)
from dexforce_core.transforms import look_at, mat_from_quat, quat_from_mat, quat_mul
from dexforce_core.validate import finite_array, finite_float

# Menagerie's palm orientation (fingers along +x, palm facing +z), then 180 deg about x.
_MENAGERIE_PALM_QUAT = np.array([0.0, 1.0, 0.0, 1.0]) / np.sqrt(2.0)
REF_SITE = "world_ref"
PALM_DOWN_QUAT = quat_mul(np.array([0.0, 1.0, 0.0, 0.0]), _MENAGERIE_PALM_QUAT)


@dataclasses.dataclass(frozen=True)
class HandCfg:
    """Where the hand hangs and how it is actuated and sensed.

    Attributes:
        palm_pos: palm origin in the world, m. The table top is z = 0.
        timestep: physics step, s.
        torque_limit: motor torque limit per joint, N m.
        camera_eye / camera_target: wrist camera placement relative to palm_pos, m (world axes).
        camera_fovy: vertical field of view, deg (wide: the real camera wears a fisheye lens).
        table: add the table (a box whose top is z = 0).
        joint_damping / joint_armature: per joint, N m s/rad and kg m^2. Menagerie's
            damping of 1 suits its stiff position servos but would swamp a 310 N/m
            fingertip impedance; these values model a back-drivable geared finger.
    """

    palm_pos: tuple[float, float, float] = (0.0, 0.0, 0.115)
    timestep: float = PHYSICS_TIMESTEP_S
    torque_limit: float = TORQUE_LIMIT_NM
    camera_eye: tuple[float, float, float] = (-0.04, 0.0, -0.03)  # under the wrist
    camera_target: tuple[float, float, float] = (0.08, 0.02, -0.115)  # the table under the fingers
    camera_fovy: float = 80.0
    table: bool = True
    joint_damping: float = 0.005
    joint_armature: float = 0.0001

    def __post_init__(self) -> None:
        finite_array("palm_pos", self.palm_pos, (3,))
        finite_array("camera_eye", self.camera_eye, (3,))
        finite_array("camera_target", self.camera_target, (3,))
        finite_float("timestep", self.timestep, lo=1e-4, hi=0.01)
        finite_float("torque_limit", self.torque_limit, lo=0.01, hi=5.0)
        finite_float("camera_fovy", self.camera_fovy, lo=10.0, hi=150.0)
        finite_float("joint_damping (N m s/rad)", self.joint_damping, lo=0.0, hi=5.0)
        finite_float("joint_armature (kg m^2)", self.joint_armature, lo=0.0, hi=0.1)


def build_hand_spec(cfg: HandCfg = HandCfg()) -> mujoco.MjSpec:
    """The hand scene as an MjSpec, ready for tasks to add objects and fixtures."""
    spec = load_allegro_spec()
    spec.modelname = "dexforce_allegro"
    spec.option.timestep = cfg.timestep
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.impratio = 10.0
    palm = spec.body("palm")
    palm.pos = np.asarray(cfg.palm_pos, float)
    palm.quat = PALM_DOWN_QUAT
    _fingertip_sensors(spec)
    _actuation(spec, cfg)
    _stiff_contacts(spec)
    _wrist_camera(spec, cfg)
    _world(spec, cfg)
    return spec


def _actuation(spec: mujoco.MjSpec, cfg: HandCfg) -> None:
    limit = cfg.torque_limit
    for joint in spec.joints:
        if joint.name in JOINT_NAMES:
            joint.damping = np.array([cfg.joint_damping, 0.0, 0.0])
            joint.armature = cfg.joint_armature
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.actfrcrange = np.array([-limit, limit])
            joint.actgravcomp = True
    for body in spec.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    for act in spec.actuators:  # Menagerie's position servos -> torque motors
        act.set_to_motor()
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = np.array([-limit, limit])
    for name in JOINT_NAMES:
        hold = spec.add_actuator(
            name=f"{name}_hold", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        hold.set_to_position(kp=1.0, kv=0.03)
    spec.worldbody.add_site(name=REF_SITE, size=[0.001, 0, 0], group=5)
    for f in FINGERS:
        for axis, gear in zip("xyz", np.eye(3), strict=True):
            imp = spec.add_actuator(
                name=f"{f}_imp_{axis}",
                target=f"{f}_tip",
                refsite=REF_SITE,
                trntype=mujoco.mjtTrn.mjTRN_SITE,
            )
            imp.gear = np.concatenate([gear, np.zeros(3)])
            imp.set_to_position(kp=0.0, kv=0.0)


# Stiff, little-penetrating contacts (time constant 2.5 physics steps): a fingertip
# pressing d into a surface then deflects the spring by ~d, as on the real hand.
CONTACT_SOLREF = (0.005, 1.0)
CONTACT_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)


TIP_FRICTION = 1.0  # rubber fingertips; MuJoCo takes the larger friction of two geoms


def _stiff_contacts(spec: mujoco.MjSpec) -> None:
    for geom in spec.geoms:
        if geom.contype or geom.conaffinity:
            geom.solref = np.array(CONTACT_SOLREF)
            geom.solimp = np.array(CONTACT_SOLIMP)
    for f in FINGERS:
        for geom in spec.body(f"{f}_tip").geoms:
            if geom.contype or geom.conaffinity:
                geom.friction = np.array([TIP_FRICTION, 0.005, 0.0001])


def _fingertip_sensors(spec: mujoco.MjSpec) -> None:
    for f in FINGERS:
        tip = spec.body(f"{f}_tip")
        tip.add_site(
            name=f"{f}_ft",
            pos=[0, 0, SENSOR_OFFSET_M[f]],
            size=[0.004, 0, 0],
            rgba=[0.1, 0.8, 0.1, 0.6],
            group=4,
        )
        tip.add_site(
            name=f"{f}_tip",
            pos=[0, 0, TIP_OFFSET_M[f]],
            size=[0.003, 0, 0],
            rgba=[0.2, 0.4, 1.0, 0.6],
            group=4,
        )
        for kind, stype in (
            ("force", mujoco.mjtSensor.mjSENS_FORCE),
            ("torque", mujoco.mjtSensor.mjSENS_TORQUE),
        ):
            spec.add_sensor(
                name=f"{f}_{kind}", type=stype, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{f}_ft"
            )


def _wrist_camera(spec: mujoco.MjSpec, cfg: HandCfg) -> None:
    # The camera is fixed to the palm: express its world placement in the palm frame.
    R_palm = mat_from_quat(PALM_DOWN_QUAT)
    R_cam_w = look_at(np.asarray(cfg.camera_eye), np.asarray(cfg.camera_target))
    spec.body("palm").add_camera(
        name="wrist",
        pos=R_palm.T @ np.asarray(cfg.camera_eye, float),
        quat=quat_from_mat(R_palm.T @ R_cam_w),
        fovy=cfg.camera_fovy,
    )


def _world(spec: mujoco.MjSpec, cfg: HandCfg) -> None:
    spec.visual.quality.shadowsize = 0  # shadows dominate CPU rendering cost
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    world = spec.worldbody
    world.add_light(name="key", pos=[0.3, -0.2, 0.8], dir=[-0.3, 0.2, -1.0], castshadow=False)
    if cfg.table:
        spec.add_material(name="table", rgba=[0.72, 0.68, 0.62, 1.0])
        world.add_geom(
            name="table",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.3, 0.3, 0.02],
            pos=[0.05, 0.0, -0.02],
            material="table",
            friction=[0.5, 0.005, 0.0001],
            solref=CONTACT_SOLREF,
            solimp=CONTACT_SOLIMP,
        )
