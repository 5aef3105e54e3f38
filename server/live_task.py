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

`start_script()` (`LiveSession.run_script`) runs the task's scripted operator from the
current fingertips: the goals then follow `Task.script` per physics step, exactly like
`kinesthetic_demo`, until the script ends or `set_operator_goals` takes over.
`outcome()` is the task's judgement of the current state.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from dexforce_core.control import K_P_DEFAULT, K_V_DEFAULT
from dexforce_core.errors import ConfigError
from dexforce_core.hand import JOINT_NAMES
from dexforce_core.operator import KinestheticOperator
from dexforce_core.pipeline import smooth_path
from dexforce_core.recording import Frame, RecordingMeta
from dexforce_core.tasks import FRAME_HZ, Outcome, TaskEnv, get_task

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
        self._script: Callable[[float], np.ndarray] | None = None
        self._script_end = 0.0
        self._script_t0 = 0.0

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
        env = self._require()
        rng = np.random.default_rng([self._seed, 1])  # the seeded variation collect uses
        waypoints = env.task.script(env.init, env.tips(), rng)
        self._script = smooth_path(waypoints)
        self._script_end = float(waypoints[-1].t)
        self._script_t0 = float(env.data.time)

    def step(self) -> None:
        """Advance half a frame: operator springs + physics every physics step."""
        env, op = self._require(), self._require_operator()
        steps = env.steps_per_frame // TICKS_PER_FRAME
        for _ in range(steps):
            if self._script is not None:
                t = env.data.time - self._script_t0
                op.set_goal(self._script(t))
                if t > self._script_end:
                    self._script = None
            op.apply(env.data)
            env.sim.step(1)

    def frame(self) -> Frame:
        env, op = self._require(), self._require_operator()
        s = env.sense()
        names = env.hand.link_names
        pos, quat = env.hand.link_poses(env.data)
        return Frame(
            t=float(env.data.time),
            x_o=s["x_o"],
            f=s["f"],
            moment=s["moment"],
            contact=s["contact"],
            q=s["q"],
            qd=s["qd"],
            tau=s["tau"],
            operator=op.hand_points(env.data),  # grip points, not the goals
            objects=env.object_poses(),
            links={n: (pos[i], quat[i]) for i, n in enumerate(names)},
        )

    def meta(self) -> RecordingMeta:
        env = self._require()
        return RecordingMeta(
            task=env.info.name,
            seed=self._seed,
            stage="kinesthetic",
            fingers=tuple(env.info.fingers),
            rate_hz=FRAME_HZ,
            timestep=float(env.model.opt.timestep),
            k_p=K_P_DEFAULT,
            k_v=K_V_DEFAULT,
            extra={"init": env.init, "variant": env.variant, "operator": "live"},
        )

    def scene_xml(self) -> str | None:
        return self._require().scene_xml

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
