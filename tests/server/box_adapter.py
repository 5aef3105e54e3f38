"""A real, tiny `LiveAdapter` for the live-session tests: a box on a plane in MuJoCo.

The fingertip goal pulls the box with a spring (xfrc_applied), the way the task
adapter's operator pulls a finger; the box stands in for the one active fingertip.
The task ("box") succeeds once the box has moved 3 cm from where the reset put it.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforce_core.errors import ConfigError
from dexforce_core.recording import Frame, RecordingMeta
from dexforce_core.tasks import Outcome

XML = """
<mujoco>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="box" pos="0 0 0.05">
      <freejoint/>
      <geom type="box" size="0.05 0.05 0.05" mass="0.2"/>
    </body>
  </worldbody>
</mujoco>
"""
STIFFNESS = 20.0  # N/m
MOVED_M = 0.03  # how far the box must move for a success


class BoxAdapter:
    fingers = ("ff",)
    joint_names = ("x", "y", "z")
    control_dt = 0.02  # 10 physics steps

    def __init__(self) -> None:
        self.model = mujoco.MjModel.from_xml_string(XML)
        self.data = mujoco.MjData(self.model)
        self._target: np.ndarray | None = None
        self._task, self._seed = "box", 0
        self._body = self.model.body("box").id
        self._start = np.zeros(3)

    def reset(self, task: str, seed: int) -> None:
        if task != "box":
            raise ConfigError(f"unknown task {task!r}; known tasks: box")
        self._task, self._seed = task, seed
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:2] = np.random.default_rng(seed).uniform(-0.1, 0.1, 2)
        mujoco.mj_forward(self.model, self.data)
        self._target = None
        self._start = self.data.xpos[self._body].copy()

    @property
    def operator_goals(self) -> np.ndarray:
        return (self.data.xpos[self._body] if self._target is None else self._target)[None]

    def set_operator_goals(self, goals: np.ndarray) -> None:
        self._target = np.array(goals[0], dtype=float)

    def step(self) -> None:
        for _ in range(round(self.control_dt / self.model.opt.timestep)):
            self.data.xfrc_applied[self._body, :3] = self._pull()
            mujoco.mj_step(self.model, self.data)

    def _pull(self) -> np.ndarray:
        if self._target is None:
            return np.zeros(3)
        return STIFFNESS * (self._target - self.data.xpos[self._body])

    def frame(self) -> Frame:
        pos = self.data.qpos[:3].copy()
        return Frame(
            t=float(self.data.time),
            x_o=pos[None],
            f=self._pull()[None],
            moment=np.zeros((1, 3)),
            contact=np.array([self.data.ncon > 0]),
            q=pos,
            qd=self.data.qvel[:3].copy(),
            tau=np.zeros(3),
            operator=(pos if self._target is None else self._target)[None],
        )

    def meta(self) -> RecordingMeta:
        return RecordingMeta(
            task=self._task, seed=self._seed, stage="kinesthetic", fingers=self.fingers,
            timestep=self.model.opt.timestep,
        )  # fmt: skip

    def scene_xml(self) -> str:
        return XML

    def outcome(self) -> Outcome:
        moved = float(np.linalg.norm(self.data.xpos[self._body] - self._start))
        label = "success" if moved >= MOVED_M else "failure"
        return Outcome(label, f"box moved {moved * 1000:.0f} mm")
