"""Per-finger Cartesian impedance control (DexForce, Eq. 1).

    F   = k_p (x_d - x_c) - k_v xdot_c          (N, world, per fingertip)
    tau = J^T F + g                              (N m, per finger joint)

`J` is the fingertip's 3x4 positional Jacobian w.r.t. its finger's joints and `g` the
gravity compensation. The law is evaluated by MuJoCo's actuator pipeline at every
physics step (see `dexforce_core.hand.scene`): this class sets the gains of the
impedance actuators of the active fingers and the posture servos of the others, and
writes the targets. `reference_torques` computes Eq. 1 in numpy for checking.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np

from dexforce_core.constants import K_P_DEFAULT, K_V_DEFAULT
from dexforce_core.errors import ConfigError
from dexforce_core.hand.hand import Hand
from dexforce_core.kinds import FINGERS
from dexforce_core.validate import finite_array, finite_float


@dataclasses.dataclass(frozen=True)
class ImpedanceCfg:
    """Gains. k_p in N/m, k_v in N s/m; posture gains of idle fingers in N m/rad, N m s/rad."""

    k_p: float = K_P_DEFAULT
    k_v: float = K_V_DEFAULT
    posture_kp: float = 1.0
    posture_kd: float = 0.03

    def __post_init__(self) -> None:
        finite_float("k_p (N/m)", self.k_p, lo=0.0, hi=5000.0)
        finite_float("k_v (N s/m)", self.k_v, lo=0.0, hi=100.0)
        finite_float("posture_kp (N m/rad)", self.posture_kp, lo=0.0, hi=50.0)
        finite_float("posture_kd (N m s/rad)", self.posture_kd, lo=0.0, hi=5.0)


def _set_servo(model: mujoco.MjModel, act: np.ndarray, kp: float, kv: float) -> None:
    """Make actuators `act` position servos force = kp (ctrl - length) - kv velocity."""
    model.actuator_gainprm[act, 0] = kp
    model.actuator_biasprm[act, 1] = -kp
    model.actuator_biasprm[act, 2] = -kv


class ImpedanceController:
    """Fingertip impedance for `fingers`; the other fingers hold `posture`.

    Configures the model's actuators on construction (a model serves one controller
    at a time). `set_targets` is all a control tick needs.

    Args:
        hand: the hand view of the model.
        fingers: fingers under impedance control, e.g. ("ff",) or ("ff", "th").
        cfg: gains.
        posture: (16,) joint posture, rad, held by the other fingers.
        free: fingers whose motors only compensate gravity (kinesthetic teaching: the
            operator moves them), neither impedance- nor posture-controlled.
    """

    def __init__(
        self,
        hand: Hand,
        fingers: Sequence[str],
        cfg: ImpedanceCfg = ImpedanceCfg(),
        posture: np.ndarray | None = None,
        free: Sequence[str] = (),
    ):
        self.hand = hand
        self.cfg = cfg
        self.fs = hand.fingers(fingers) if fingers else None
        self.fingers = self.fs.names if self.fs else ()
        self.posture = (
            np.zeros(16) if posture is None else finite_array("posture (rad)", posture, (16,))
        )
        m = hand.model
        active = [FINGERS.index(f) for f in self.fingers]
        free_ids = [FINGERS.index(f) for f in hand.fingers(free).names] if free else []
        idle = [i for i in range(4) if i not in active and i not in free_ids]
        _set_servo(m, hand.imp_ids.ravel(), 0.0, 0.0)
        _set_servo(m, hand.hold_ids, 0.0, 0.0)
        if active:
            _set_servo(m, hand.imp_ids[active].ravel(), cfg.k_p, cfg.k_v)
        if idle:
            _set_servo(m, hand.hold_ids.reshape(4, 4)[idle].ravel(), cfg.posture_kp, cfg.posture_kd)
        self._imp = hand.imp_ids[active].ravel()
        self._hold = hand.hold_ids

    def start(self, data: mujoco.MjData) -> None:
        """Posture targets and zero feed-forward; targets at the current fingertips."""
        data.ctrl[self._hold] = self.posture
        data.ctrl[self.hand.act_ids] = 0.0
        if self.fs is not None:
            data.ctrl[self._imp] = data.site_xpos[self.fs.tip_site].ravel()

    def set_targets(self, data: mujoco.MjData, x_d: np.ndarray) -> None:
        """Fingertip targets x_d, (n, 3) m, world, tracked from the next physics step."""
        data.ctrl[self._imp] = np.asarray(x_d, dtype=np.float64).ravel()

    def reference_torques(self, data: mujoco.MjData, x_d: np.ndarray) -> np.ndarray:
        """Eq. 1 in numpy for the active fingers: J^T F + g, unclipped, (n, 4) N m.
        Needs current kinematics (after `mj_forward` or `mj_step1`)."""
        fs = self.fs
        if fs is None:
            raise ConfigError(
                "reference_torques needs impedance-controlled fingers; this controller has none"
            )
        J = self.hand.tip_jacobians(data, fs)
        F = self.cfg.k_p * (x_d - data.site_xpos[fs.tip_site]) - self.cfg.k_v * (J @ data.qvel)
        tau = np.einsum("nij,ni->nj", J, F)
        return np.take_along_axis(tau, fs.dofs, axis=1) + data.qfrc_gravcomp[fs.dofs]
