"""Runtime view of the hand inside a compiled scene: indices, fingertip kinematics, F/T readings."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np

from dexforce_core.constants import CONTACT_THRESHOLD_N
from dexforce_core.errors import ConfigError
from dexforce_core.hand.allegro import FINGERS, JOINT_NAMES
from dexforce_core.validate import choice

GRAVITY_W = np.array([0.0, 0.0, -9.81])
LINK_PARTS = ("base", "proximal", "medial", "distal", "tip")


def in_contact(f: np.ndarray, threshold_n: float = CONTACT_THRESHOLD_N) -> np.ndarray:
    """The paper's binary contact, |f| > threshold: `f` (..., 3) N -> (...) bool."""
    return np.linalg.norm(np.asarray(f, dtype=np.float64), axis=-1) > threshold_n


def check_fingers(fingers: Sequence[str]) -> tuple[str, ...]:
    """Validate finger names (unique, known); returns them as a tuple in the given order."""
    fingers = tuple(fingers)
    if not fingers:
        raise ConfigError(f"at least one finger is needed; allowed: {', '.join(FINGERS)}")
    for f in fingers:
        choice("finger", f, FINGERS)
    if len(set(fingers)) != len(fingers):
        raise ConfigError(f"fingers must be unique, got {fingers}")
    return fingers


@dataclasses.dataclass(frozen=True)
class Fingers:
    """Pre-validated indices of a subset of fingers (hot paths index with these, no checks).

    Every array is in the order of `names`; per-finger joint arrays have shape (n, 4).
    """

    names: tuple[str, ...]
    tip_site: np.ndarray
    ft_site: np.ndarray
    tip_body: np.ndarray
    tip_mass: np.ndarray
    force_adr: np.ndarray  # (n, 3) sensordata indices
    torque_adr: np.ndarray  # (n, 3)
    qpos: np.ndarray  # (n, 4)
    dofs: np.ndarray  # (n, 4)
    acts: np.ndarray  # (n, 4)

    def __len__(self) -> int:
        return len(self.names)


class Hand:
    """Indices and readings of the Allegro hand in a model built by `build_hand_spec`.

    Readings are in the world frame. `f` is the force the fingertip exerts on the
    environment, tared for the tip's own weight: the F/T sensor reads the wrench the
    distal link applies to the tip, which at rest holds the tip up against gravity.
    """

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        joint_ids = np.array([model.joint(n).id for n in JOINT_NAMES])
        self.qpos_adr = model.jnt_qposadr[joint_ids]
        self.dof_adr = model.jnt_dofadr[joint_ids]
        self.act_ids = np.array([model.actuator(f"{n[:2]}a{n[-1]}").id for n in JOINT_NAMES])
        self.hold_ids = np.array([model.actuator(f"{n}_hold").id for n in JOINT_NAMES])
        self.imp_ids = np.array(
            [[model.actuator(f"{f}_imp_{a}").id for a in "xyz"] for f in FINGERS]
        )
        self.torque_limit = model.jnt_actfrcrange[joint_ids, 1].copy()
        self.link_names = ("palm",) + tuple(f"{f}_{p}" for f in FINGERS for p in LINK_PARTS)
        self.link_body = np.array([model.body(n).id for n in self.link_names])
        self.all = self.fingers(FINGERS)
        self._jac = np.zeros((4, 3, model.nv))

    def fingers(self, names: Sequence[str]) -> Fingers:
        """Indices of the named fingers; raises ConfigError for unknown or repeated names."""
        names = check_fingers(names)
        m = self.model
        ids = [FINGERS.index(f) for f in names]

        def sensor(f: str, kind: str) -> np.ndarray:
            return m.sensor_adr[m.sensor(f"{f}_{kind}").id] + np.arange(3)

        tip_body = np.array([m.body(f"{f}_tip").id for f in names])
        return Fingers(
            names=names,
            tip_site=np.array([m.site(f"{f}_tip").id for f in names]),
            ft_site=np.array([m.site(f"{f}_ft").id for f in names]),
            tip_body=tip_body,
            tip_mass=m.body_mass[tip_body].copy(),
            force_adr=np.stack([sensor(f, "force") for f in names]),
            torque_adr=np.stack([sensor(f, "torque") for f in names]),
            qpos=self.qpos_adr.reshape(4, 4)[ids],
            dofs=self.dof_adr.reshape(4, 4)[ids],
            acts=self.act_ids.reshape(4, 4)[ids],
        )

    def q(self, data: mujoco.MjData) -> np.ndarray:
        return data.qpos[self.qpos_adr].copy()

    def qd(self, data: mujoco.MjData) -> np.ndarray:
        return data.qvel[self.dof_adr].copy()

    def tau(self, data: mujoco.MjData) -> np.ndarray:
        """Joint torques the motors deliver (impedance + posture + gravity + feed-forward,
        clipped to the limits), N m, (16,)."""
        return data.qfrc_actuator[self.dof_adr].copy()

    def set_q(self, data: mujoco.MjData, q: np.ndarray) -> None:
        data.qpos[self.qpos_adr] = q
        data.qvel[self.dof_adr] = 0.0

    def tip_pos(self, data: mujoco.MjData, fs: Fingers) -> np.ndarray:
        """Fingertip positions x (m, world), shape (n, 3)."""
        return data.site_xpos[fs.tip_site]

    def tip_jacobians(self, data: mujoco.MjData, fs: Fingers) -> np.ndarray:
        """Positional Jacobians of the fingertip sites over all dofs, shape (n, 3, nv).
        Only the finger's own 4 columns are non-zero (the palm is fixed). A view into a
        buffer reused by the next call."""
        jac = self._jac
        for k, site in enumerate(fs.tip_site):
            mujoco.mj_jacSite(self.model, data, jac[k], None, int(site))
        return jac[: len(fs)]

    def wrench(self, data: mujoco.MjData, fs: Fingers) -> tuple[np.ndarray, np.ndarray]:
        """Tared fingertip wrench in the world frame.

        Returns:
            f: (n, 3) N, force the fingertip exerts on the environment.
            moment: (n, 3) N m, its moment about the F/T site.
        """
        R = data.site_xmat[fs.ft_site].reshape(-1, 3, 3)
        f_s = data.sensordata[fs.force_adr]
        t_s = data.sensordata[fs.torque_adr]
        weight = fs.tip_mass[:, None] * GRAVITY_W  # gravity on each tip, N
        f_w = (R @ f_s[:, :, None])[:, :, 0] + weight
        lever = data.xipos[fs.tip_body] - data.site_xpos[fs.ft_site]
        m_w = (R @ t_s[:, :, None])[:, :, 0] + np.cross(lever, weight)
        return f_w, m_w

    def link_poses(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """World poses of the hand's links: positions (L, 3), quaternions wxyz (L, 4)."""
        return data.xpos[self.link_body].copy(), data.xquat[self.link_body].copy()
