"""The live session's types: the simulation it drives, and what its readers see.

The task-simulation binding is the `LiveAdapter` protocol, kept narrow so the task suite
can provide it (`dexforce_core.tasks` + the operator model):
- `reset(task, seed)`: build or reset the scene for `task`, initial configuration from
  `seed`; afterwards `model`, `data`, `fingers`, `joint_names`, `control_dt` describe it.
  Raise ConfigError/NotFoundError for unknown tasks or bad seeds.
- `set_operator_goals(goals)`, `operator_goals`: the fingertip goals, (n_fingers, 3) m,
  world: where each active fingertip should go (the UI's drag handles; the script's
  while it runs). Not the operator's grip points, which `frame()` has on `operator`.
- `step()`: advance the sim by `control_dt` s (controller + operator + physics);
  raise SimulationDivergedError when it diverges.
- `frame()`: the current state as a recording `Frame` (sensed x_o, f, moments, joints,
  operator grip points for `/operator`, object poses).
- `meta()`: the `RecordingMeta` of a kinesthetic recording of the current scene
  (task, seed, stage "kinesthetic", fingers, rates, gains); `scene_xml()`: the MJCF;
  optional `scene_assets()`: the files the MJCF names (name -> bytes), stored with it so
  the recording compiles alone.
- `outcome()`: the task's judgement of the current state (`Outcome`: label, reason);
  a recording is labelled with it when it ends, unless the caller gives a label (or
  the simulation failed: "failure").
- optional `start_script()` and `script_running`: the task's scripted operator drives
  the fingertip goals from now on (`LiveSession.run_script`), until its script ends or
  `set_operator_goals` takes over; optional `demo_s()`: how long a scripted demo of the
  current scene lasts, s (what `record_demo` records, as Stage-1 collection does).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import mujoco
import numpy as np

from dexforce_core.errors import DexForceError
from dexforce_core.recording import Frame, RecordingMeta

if TYPE_CHECKING:  # the task suite stays out of the session's imports
    from dexforce_core.tasks import Outcome


class LiveUnavailableError(DexForceError):
    """No live simulation can run (no adapter installed, or the session is stopped)."""


class LiveAdapter(Protocol):
    """The task-simulation binding; see the module docstring."""

    # Read-only members: plain attributes and properties both satisfy them.
    @property
    def model(self) -> mujoco.MjModel: ...
    @property
    def data(self) -> mujoco.MjData: ...
    @property
    def fingers(self) -> tuple[str, ...]: ...
    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def control_dt(self) -> float: ...
    @property
    def operator_goals(self) -> np.ndarray: ...

    def reset(self, task: str, seed: int) -> None: ...
    def set_operator_goals(self, goals: np.ndarray) -> None: ...
    def step(self) -> None: ...
    def frame(self) -> Frame: ...
    def meta(self) -> RecordingMeta: ...
    def scene_xml(self) -> str | None: ...
    def outcome(self) -> Outcome: ...


@dataclass(frozen=True)
class LiveRecording:
    """A finished kinesthetic recording: where it is and the outcome written into it.

    `label` is one of OUTCOMES; `reason` says who judged it and why."""

    path: Path
    label: str
    reason: str


@dataclass(frozen=True)
class LiveSnapshot:
    """What readers see; arrays are copies. `model` is shared and must not be modified.

    `operator_goals`: finger -> fingertip goal (3,) m, world (`frame.operator` holds the
    grip points instead); `last_recording`: the recording that ended last, if any;
    `warning`: what is wrong with the recording in progress (it started in contact)."""

    version: int = 0
    available: bool = False
    task: str | None = None
    seed: int | None = None
    fingers: tuple[str, ...] = ()
    sim_time: float = 0.0
    playing: bool = False
    recording_id: str | None = None
    frames_recorded: int = 0
    script_running: bool = False
    qpos: np.ndarray | None = None
    frame: Frame | None = None
    operator_goals: dict[str, np.ndarray] | None = None
    last_recording: LiveRecording | None = None
    model: mujoco.MjModel | None = field(default=None, repr=False)
    error: str | None = None
    warning: str | None = None
    demo_running: bool = False
    meta: RecordingMeta | None = field(default=None, repr=False)
    """What a recording started now would be labelled with (task, seed, init...)."""
