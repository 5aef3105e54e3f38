"""What a task is: its scene, fingers, seeded initial configurations, outcome and script.

A task module defines one `Task` subclass and registers it (`@register`). Tasks are
stateless descriptions; `TaskEnv` (dexforce_core.tasks.env) runs one.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np

from dexforce_core.errors import ConfigError
from dexforce_core.hand import HandCfg
from dexforce_core.kinds import OUTCOMES, OutcomeLabel


@dataclasses.dataclass(frozen=True)
class TaskInfo:
    """Public description of a task (what `dexforce tasks` and GET /api/tasks list)."""

    name: str
    fingers: tuple[str, ...]
    description: str
    success: str
    partial: str
    variants: tuple[str, ...] = ("default",)
    image_size: int = 128
    duration_s: float = 6.0


@dataclasses.dataclass(frozen=True)
class Outcome:
    label: OutcomeLabel
    reason: str

    def __post_init__(self) -> None:
        if self.label not in OUTCOMES:
            raise ConfigError(
                f"unknown outcome label {self.label!r}; allowed: {', '.join(OUTCOMES)}"
            )


@dataclasses.dataclass(frozen=True)
class Waypoint:
    """The operator's fingertip goals at time t (s): (n_fingers, 3) m, world. (The grip
    points that follow from them are what `/operator` records.)"""

    t: float
    points: np.ndarray


class Task(abc.ABC):
    """One manipulation task. Subclasses set `info` and implement the methods below."""

    info: TaskInfo
    hand_cfg: HandCfg = HandCfg()
    posture: np.ndarray = np.array([0, 0.15, 0.3, 0.3] * 3 + [0.3, 0.0, 0.2, 0.2])
    """Initial joint posture (16,), rad; idle fingers hold it."""

    @abc.abstractmethod
    def build(self, spec: mujoco.MjSpec, variant: str) -> None:
        """Add objects and fixtures to the hand scene."""

    @abc.abstractmethod
    def sample(self, rng: np.random.Generator, variant: str) -> dict:
        """A JSON-serialisable initial configuration (object poses, ...) from `rng`."""

    @abc.abstractmethod
    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> None:
        """Put the objects in `init`'s configuration (the hand is set by the env)."""

    @abc.abstractmethod
    def outcome(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> Outcome:
        """Judge the final state."""

    @abc.abstractmethod
    def script(self, init: dict, tips0: np.ndarray, rng: np.random.Generator) -> Sequence[Waypoint]:
        """Operator waypoints that complete the task from `init`, with seeded variation.
        `tips0` (n, 3) are the used fingertips at rest."""

    object_names: tuple[str, ...] = ()
    """Free bodies whose poses are recorded on /objects."""

    def init_from_pose(self, pos_w: np.ndarray, quat_w: np.ndarray, variant: str) -> dict:
        """The initial configuration (as `sample` returns it) that starts the task's object
        (`object_names[0]`) at position `pos_w` (3,) m and orientation `quat_w` (4,) wxyz,
        world: what a real demo imported for this task declares. Planar objects take x, y
        and the yaw about +z. ConfigError for tasks whose configuration a pose cannot
        give."""
        raise ConfigError(
            f"task {self.info.name} cannot take its initial configuration from an object "
            f"pose; give it as the map's object.init (keys: {', '.join(self.init_keys(variant))})"
        )

    def init_keys(self, variant: str) -> tuple[str, ...]:
        """The keys of this task's initial configurations."""
        return tuple(self.sample(np.random.default_rng(0), variant))

    def episode_s(self, init: dict) -> float:
        """How long an episode from `init` lasts, s: the scripted demo's length (replays
        follow the recording; rollouts get a margin on top). `info.duration_s` unless a
        configuration needs more time (e.g. more turns of a nut)."""
        return self.info.duration_s

    def goal(self, init: dict) -> np.ndarray | None:
        """Position (3,) m, world, of the goal marker drawn in the scene for `init`, or None
        when the task has none. The wrist image shows the marker; state observations carry
        this position in its place (see `dexforce_core.learn.features`)."""
        return None
