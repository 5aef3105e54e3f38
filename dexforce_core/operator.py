"""The simulated kinesthetic operator.

A person teaching kinesthetically grips each used finger proximal of the F/T sensor
and moves it. We model the grip as a stiff spring-damper between the operator's hand
point `p_op` and an attachment point on the finger's distal link (below the sensor, so
the sensor reads only the fingertip's contact wrench):

    F_op = K (p_op - p_att) - D pdot_att          applied to the distal link at p_att

The motors only compensate gravity. The operator steers by what they see: to bring the
fingertip to a goal x_goal they hold their grip point at x_goal + (p_att - x_tip), so
pressing a goal a depth d into a surface pushes with about K d.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np

from dexforce_core.hand import Hand
from dexforce_core.validate import finite_array, finite_float

ATTACH_OFFSET_M = 0.008  # along the distal link's z: middle of the distal phalanx


@dataclasses.dataclass(frozen=True)
class OperatorCfg:
    stiffness: float = 800.0  # N/m, a firm grip
    damping: float = 6.0  # N s/m

    def __post_init__(self) -> None:
        finite_float("operator stiffness (N/m)", self.stiffness, lo=1.0, hi=1e5)
        finite_float("operator damping (N s/m)", self.damping, lo=0.0, hi=1e3)


class KinestheticOperator:
    """Applies the grip springs of the used fingers each physics step."""

    def __init__(
        self,
        model: mujoco.MjModel,
        hand: Hand,
        fingers: Sequence[str],
        cfg: OperatorCfg = OperatorCfg(),
    ):
        self.model, self.hand, self.cfg = model, hand, cfg
        self.fs = hand.fingers(fingers)
        self.body = np.array([model.body(f"{f}_distal").id for f in self.fs.names])
        self.goal = np.zeros((len(self.fs), 3))
        self._jac = np.zeros((3, model.nv))

    def attach_points(self, data: mujoco.MjData) -> np.ndarray:
        """World positions of the grip points, (n, 3)."""
        R = data.xmat[self.body].reshape(-1, 3, 3)
        return data.xpos[self.body] + R[:, :, 2] * ATTACH_OFFSET_M

    def hand_points(self, data: mujoco.MjData) -> np.ndarray:
        """Where the operator holds their grip now, (n, 3): goal + (p_att - x_tip)."""
        return self.goal + self.attach_points(data) - data.site_xpos[self.fs.tip_site]

    def set_goal(self, tips: np.ndarray) -> None:
        """Fingertip goals (n, 3), m, world."""
        self.goal = finite_array("operator fingertip goals (m)", tips, (len(self.fs), 3))

    def apply(self, data: mujoco.MjData) -> None:
        """Write the grip forces into `data.qfrc_applied` (call before each physics step)."""
        data.qfrc_applied[:] = 0.0
        p_att = self.attach_points(data)
        p_op = self.goal + p_att - data.site_xpos[self.fs.tip_site]
        for k, body in enumerate(self.body):
            mujoco.mj_jac(self.model, data, self._jac, None, p_att[k], int(body))
            v = self._jac @ data.qvel
            force = self.cfg.stiffness * (p_op[k] - p_att[k]) - self.cfg.damping * v
            data.qfrc_applied += force @ self._jac

    def release(self, data: mujoco.MjData) -> None:
        data.qfrc_applied[:] = 0.0
