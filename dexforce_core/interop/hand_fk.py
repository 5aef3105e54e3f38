"""`HandFK`: forward kinematics of the studio's Allegro model from joint angles.

What a real demo's joint angles mean in the studio: fingertip positions x_o (the `{f}_tip`
sites, world), the distal links' poses (which carry the fingertip F/T sensors) and every
hand link's pose (drawn like a simulated demo's /tf). Runs `mj_kinematics` on a private
`MjData` of a model built by `build_hand_spec` (a task's scene works too: same hand).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from dexforce_core.hand import Hand


class HandFK:
    """Poses of the hand for joint angles q (16,) rad in `JOINT_NAMES` order.

    Args:
        model: a compiled scene holding the studio's hand.
        fingers: the fingers whose tips and distal links are reported, in this order.
    """

    def __init__(self, model: mujoco.MjModel, fingers: Sequence[str]) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.hand = Hand(model)
        self.fs = self.hand.fingers(fingers)
        self._distal = np.array([model.body(f"{f}_distal").id for f in self.fs.names])
        self._palm = model.body("palm").id
        mujoco.mj_kinematics(model, self.data)

    def pose(self, q: np.ndarray) -> None:
        """Set the joint angles (16,) rad and run forward kinematics."""
        self.data.qpos[self.hand.qpos_adr] = q
        mujoco.mj_kinematics(self.model, self.data)

    def tips(self) -> np.ndarray:
        """(n, 3) m, world: the fingertip points x_o."""
        return self.data.site_xpos[self.fs.tip_site].copy()

    def distal(self) -> tuple[np.ndarray, np.ndarray]:
        """The distal links' orientations (n, 3, 3) and positions (n, 3) m, world."""
        d = self.data
        return d.xmat[self._distal].reshape(-1, 3, 3).copy(), d.xpos[self._distal].copy()

    def palm(self) -> tuple[np.ndarray, np.ndarray]:
        """The palm's orientation (3, 3) and position (3,) m, world (fixed)."""
        d = self.data
        return d.xmat[self._palm].reshape(3, 3).copy(), d.xpos[self._palm].copy()

    def links(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Hand link name -> (position (3,) m, quaternion wxyz (4,)), world."""
        pos, quat = self.hand.link_poses(self.data)
        return {n: (pos[i], quat[i]) for i, n in enumerate(self.hand.link_names)}
