"""Run episodes in memory: a scripted kinesthetic demo (Stage 1) and a target replay (Stage 2).

Both return an `Episode`: the recording frames (`TaskEnv.frame`) and the outcome. The
recording layer writes the frames as they are; `Episode.arrays` stacks them into the
arrays a `RecordingReader` would return for the written file.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from dexforce_core.errors import SimulationDivergedError
from dexforce_core.hand import JOINT_NAMES, WristCamera
from dexforce_core.recording import Frame
from dexforce_core.recording.array_cache import ColumnBuffer
from dexforce_core.recording.frame import FrameLayout
from dexforce_core.tasks import OperatorScript, Outcome, TaskEnv


@dataclasses.dataclass
class Episode:
    """The frames of one episode (30 Hz, in `fingers` order) and how it ended."""

    init: dict
    fingers: tuple[str, ...]
    frames: list[Frame]
    outcome: Outcome

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    @functools.cached_property
    def arrays(self) -> dict[str, np.ndarray]:
        """The frames stacked over time, keyed like `RecordingReader.arrays()`: "t" (T,),
        "x_o", "f", "moment" (T, n, 3), "contact" (T, n), "q", "qd", "tau" (T, 16),
        "targets" / "operator" (T, n, 3) when recorded, "objects/<name>/pos" (T, 3), ..."""
        layout = FrameLayout.of_frame(self.frames[0], self.fingers, JOINT_NAMES)
        rows = ColumnBuffer()
        for frame in self.frames:
            rows.append(layout.row(frame))
        return layout.split_poses(rows.arrays())


class FrameCollector:
    """Collects an episode frame by frame (`TaskEnv.frame`), rendering wrist images when
    given a camera."""

    def __init__(self, env: TaskEnv, camera: WristCamera | None = None):
        self.env, self.camera = env, camera
        self.frames: list[Frame] = []

    def add(self, *, operator: np.ndarray | None = None, targets: np.ndarray | None = None) -> None:
        image = None if self.camera is None else self.camera.render(self.env.data)
        self.frames.append(self.env.frame(operator=operator, targets=targets, image=image))

    def episode(self, outcome: Outcome) -> Episode:
        return Episode(self.env.init, self.env.info.fingers, self.frames, outcome)


def kinesthetic_demo(env: TaskEnv, seed: int, *, init: dict | None = None) -> Episode:
    """Stage 1: the task's scripted operator teaches the robot from the seed's initial
    configuration (seeded variation of the script too)."""
    env.reset(seed=seed, init=init)
    op = env.use_operator()
    script = OperatorScript.start(env, seed)
    frames = FrameCollector(env)
    n = int(round(env.task.episode_s(env.init) / env.frame_dt))
    try:
        for _ in range(n):
            frames.add(operator=op.hand_points(env.data))
            env.step_frame(lambda t: op.set_goal(script.goal(t)))
        outcome = env.outcome()
    except SimulationDivergedError as exc:
        outcome = Outcome("failure", f"simulation diverged: {exc}")
    return frames.episode(outcome)


def replay_targets(
    env: TaskEnv,
    init: dict,
    targets: np.ndarray,
    *,
    camera: WristCamera | None = None,
    settle_s: float = 0.5,
) -> Episode:
    """Stage 2: reset to `init`, track `targets` (T, n, 3) at 30 Hz with the impedance
    controller, robot only; hold the last target for `settle_s`. Divergence ends the
    replay as a failure with the reason."""
    env.reset(init=init)
    ctl = env.use_impedance()
    frames = FrameCollector(env, camera)
    try:
        for x_d in targets:
            ctl.set_targets(env.data, x_d)
            frames.add(targets=x_d)
            env.step_frame()
        for _ in range(int(settle_s / env.frame_dt)):
            env.step_frame()
        outcome = env.outcome()
    except SimulationDivergedError as exc:
        outcome = Outcome("failure", f"simulation diverged: {exc}")
    return frames.episode(outcome)
