"""`TaskLiveAdapter`: the `LiveAdapter` that runs a task with the simulated kinesthetic operator.

The live session (`server.live.LiveSession`) owns the thread; this adapter is what that
thread drives, and only that thread may call it. `reset(task, seed)` builds (or reuses)
the task's `TaskEnv`, samples the seed's initial configuration and hands the used
fingers to a `KinestheticOperator` whose fingertip goals start at the resting tips.

Two kinds of point, never to be confused (both (n_fingers, 3) m, world):
- fingertip goals: where each active fingertip should go. `set_operator_goals` sets
  them, `operator_goals` reads them; the UI's drag handles sit on them.
- grip (hand) points: where the operator holds each finger to bring its tip to the
  goal, `goal + (p_att - x_tip)`. `frame()` records them on `/operator`, as Stage-1
  demos do; they are never actions.

A tick (`step`) is half a 30 Hz frame (`control_dt` = 1/60 s), so the UI gets about 60
snapshots per second while recordings stay at 30 Hz (the session samples them by sim
time).

`start_script()` (`LiveSession.run_script`) runs the task's scripted operator
(`OperatorScript`, as Stage-1 collection does) from the current fingertips until its
script ends or `set_operator_goals` takes over. Frames and metadata come from
`TaskEnv.frame` and `TaskEnv.meta`, the path every recording takes.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforce_core.errors import ConfigError
from dexforce_core.hand import JOINT_NAMES
from dexforce_core.operator import KinestheticOperator
from dexforce_core.recording import Frame, RecordingMeta
from dexforce_core.tasks import OperatorScript, Outcome, TaskEnv, get_task

TICKS_PER_FRAME = 2


class TaskLiveAdapter:
    """Runs one task at a time for the live session; only its thread may call this."""

    joint_names: tuple[str, ...] = JOINT_NAMES

    def __init__(self, variant: str = "default") -> None:
        self.variant = variant
        self._envs: dict[str, TaskEnv] = {}
        self._env: TaskEnv | None = None
        self._op: KinestheticOperator | None = None
        self._seed = 0
        self._script: OperatorScript | None = None

    # -- the LiveAdapter protocol (session thread) -------------------------------------

    @property
    def model(self) -> mujoco.MjModel:
        return self._require().model

    @property
    def data(self) -> mujoco.MjData:
        return self._require().data

    @property
    def fingers(self) -> tuple[str, ...]:
        return () if self._env is None else tuple(self._env.info.fingers)

    @property
    def control_dt(self) -> float:
        env = self._require()
        return env.frame_dt / TICKS_PER_FRAME

    @property
    def operator_goals(self) -> np.ndarray:
        """Fingertip goals (n_fingers, 3) m, world; the script's while it runs."""
        return self._require_operator().goal.copy()

    @property
    def script_running(self) -> bool:
        return self._script is not None

    def reset(self, task: str, seed: int) -> None:
        """Load `task` at the initial configuration of `seed`; the operator holds the tips.

        Raises NotFoundError (unknown task) before anything changes."""
        get_task(task)
        env = self._envs.get(task)
        if env is None:
            env = self._envs[task] = TaskEnv(task, self.variant)
        env.reset(seed=seed)
        self._env, self._seed = env, seed
        self._op = env.use_operator()
        self._script = None

    def set_operator_goals(self, goals: np.ndarray) -> None:
        """Fingertip goals (n_fingers, 3) m, world (not grip points); ends a running script.

        Raises ConfigError for a wrong shape or non-finite values."""
        self._require_operator().set_goal(goals)
        self._script = None

    def start_script(self) -> None:
        """Let the task's scripted operator drive the goals from the current fingertips."""
        self._script = OperatorScript.start(self._require(), self._seed)

    def demo_s(self) -> float:
        """How long the scripted demo of the current scene lasts (s): Stage 1's length."""
        env = self._require()
        return float(env.task.episode_s(env.init))

    def step(self) -> None:
        """Advance half a frame: operator springs + physics every physics step."""
        env = self._require()
        self._require_operator()
        env.step(env.steps_per_frame // TICKS_PER_FRAME, self._follow_script)

    def _follow_script(self, t: float) -> None:
        script = self._script
        if script is not None:
            self._require_operator().set_goal(script.goal(t))
            if script.finished(t):
                self._script = None

    def frame(self) -> Frame:
        env, op = self._require(), self._require_operator()
        return env.frame(operator=op.hand_points(env.data))  # grip points, not the goals

    def meta(self) -> RecordingMeta:
        return self._require().meta("kinesthetic", self._seed, extra={"operator": "live"})

    def scene_xml(self) -> str | None:
        return self._require().scene_xml

    def scene_assets(self) -> dict[str, bytes]:
        return self._require().scene_assets

    def outcome(self) -> Outcome:
        """The task's judgement of the current state (label, reason)."""
        return self._require().outcome()

    # -- internals ---------------------------------------------------------------------

    def _require(self) -> TaskEnv:
        if self._env is None:
            raise ConfigError("no task loaded: reset the live session with a task and seed")
        return self._env

    def _require_operator(self) -> KinestheticOperator:
        if self._op is None:
            raise ConfigError("no task loaded: reset the live session with a task and seed")
        return self._op
