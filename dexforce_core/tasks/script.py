"""A task's scripted operator in motion: seeded waypoints -> fingertip goals over time.

`OperatorScript.start(env, seed)` asks the task for its waypoints from the current
fingertips, with the seed's variation (`script_rng`), and follows them with a
smoothstep path. Stage-1 collection and live teaching both drive the kinesthetic
operator with it, so a live "Record demo" reproduces `dexforce collect` for the seed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dexforce_core.tasks.base import Waypoint

if TYPE_CHECKING:
    from dexforce_core.tasks.env import TaskEnv


def script_rng(seed: int) -> np.random.Generator:
    """The generator of a script's seeded variation for initial-configuration `seed`
    (a stream of its own, so the variation never shifts the sampled configuration)."""
    return np.random.default_rng([seed, 1])


def smooth_path(waypoints: Sequence[Waypoint]) -> Callable[[float], np.ndarray]:
    """Goal as a function of time: smoothstep between consecutive waypoints, held
    before the first and after the last."""
    ts = np.array([w.t for w in waypoints])
    pts = np.stack([np.asarray(w.points, float).reshape(-1, 3) for w in waypoints])

    def at(t: float) -> np.ndarray:
        if t <= ts[0]:
            return pts[0]
        if t >= ts[-1]:
            return pts[-1]
        i = int(np.searchsorted(ts, t, side="right")) - 1
        s = (t - ts[i]) / (ts[i + 1] - ts[i])
        s = s * s * (3 - 2 * s)
        return pts[i] + s * (pts[i + 1] - pts[i])

    return at


@dataclass(frozen=True)
class OperatorScript:
    """Fingertip goals (n, 3) m, world, of a running script; times are sim seconds.

    Attributes:
        path: goal as a function of the time since the start.
        t0: sim time at which the script started.
        duration: seconds until its last waypoint.
    """

    path: Callable[[float], np.ndarray]
    t0: float
    duration: float

    @classmethod
    def start(cls, env: TaskEnv, seed: int) -> OperatorScript:
        """The task's script from `env`'s initial configuration and current fingertips."""
        waypoints = env.task.script(env.init, env.tips(), script_rng(seed))
        return cls(smooth_path(waypoints), float(env.data.time), float(waypoints[-1].t))

    def goal(self, t: float) -> np.ndarray:
        """The fingertip goals at sim time `t`."""
        return self.path(t - self.t0)

    def finished(self, t: float) -> bool:
        """Whether sim time `t` is past the last waypoint."""
        return t - self.t0 > self.duration
