"""Run episodes in memory: a scripted kinesthetic demo (Stage 1) and a target replay (Stage 2).

Both return per-frame arrays (the recording layer writes them to MCAP) and the outcome.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from dexforce_core.control import ImpedanceCfg
from dexforce_core.errors import SimulationDivergedError
from dexforce_core.tasks import Outcome, TaskEnv, Waypoint


@dataclasses.dataclass
class Episode:
    """Frames of one episode. Every array has a leading time axis T (30 Hz)."""

    init: dict
    t: np.ndarray
    sensed: dict[str, np.ndarray]  # x_o, f, moment (T, n, 3), contact (T, n), q, qd, tau (T, 16)
    objects: dict[str, tuple[np.ndarray, np.ndarray]]  # name -> pos (T, 3), quat wxyz (T, 4)
    outcome: Outcome
    links: tuple[tuple[str, ...], np.ndarray, np.ndarray] | None = (
        None  # names, pos (T,L,3), quat (T,L,4)
    )
    operator: np.ndarray | None = None  # (T, n, 3) operator hand points
    targets: np.ndarray | None = None  # (T, n, 3) commanded targets
    images: list[np.ndarray] | None = None

    @property
    def n_frames(self) -> int:
        return len(self.t)


def smooth_path(waypoints: Sequence[Waypoint]) -> Callable[[float], np.ndarray]:
    """Goal as a function of time: smoothstep between consecutive waypoints."""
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


class FrameCollector:
    """Collects an episode frame by frame: what the robot senses, object and link poses,
    wrist images (when given a camera) and extras such as targets."""

    def __init__(self, env: TaskEnv, camera=None):
        self.env, self.camera = env, camera
        self.rows: list[dict] = []
        self.objs: list[dict] = []
        self.links: list[tuple[np.ndarray, np.ndarray]] = []
        self.images: list[np.ndarray] = []

    def add(self, **extra: np.ndarray) -> None:
        row = self.env.sense()
        row.update(extra)
        row["t"] = self.env.data.time
        self.rows.append(row)
        self.objs.append(self.env.object_poses())
        self.links.append(self.env.hand.link_poses(self.env.data))
        if self.camera is not None:
            self.images.append(self.camera.render(self.env.data))

    def episode(self, outcome: Outcome, extras: Sequence[str]) -> Episode:
        sensed_keys = ("x_o", "f", "moment", "contact", "q", "qd", "tau")
        stack = {k: np.stack([r[k] for r in self.rows]) for k in (*sensed_keys, *extras)}
        names = self.objs[0].keys() if self.objs else ()
        objects = {
            n: (np.stack([o[n][0] for o in self.objs]), np.stack([o[n][1] for o in self.objs]))
            for n in names
        }
        return Episode(
            init=self.env.init,
            t=np.array([r["t"] for r in self.rows]),
            sensed={k: stack[k] for k in sensed_keys},
            objects=objects,
            outcome=outcome,
            links=(
                self.env.hand.link_names,
                np.stack([p for p, _ in self.links]),
                np.stack([q for _, q in self.links]),
            ),
            operator=stack.get("operator"),
            targets=stack.get("targets"),
            images=self.images if self.camera is not None else None,
        )


def kinesthetic_demo(env: TaskEnv, seed: int, *, init: dict | None = None) -> Episode:
    """Stage 1: the task's scripted operator teaches the robot from the seed's initial
    configuration (seeded variation of the script too)."""
    init = env.reset(seed=seed, init=init)
    rng = np.random.default_rng([seed, 1])
    path = smooth_path(env.task.script(init, env.tips(), rng))
    op = env.use_operator()
    frames = FrameCollector(env)
    n = int(round(env.task.episode_s(init) / env.frame_dt))
    try:
        for _ in range(n):
            frames.add(operator=op.hand_points(env.data))
            env.step_frame(lambda t: op.set_goal(path(t)))
        outcome = env.outcome()
    except SimulationDivergedError as exc:
        outcome = Outcome("failure", f"simulation diverged: {exc}")
    return frames.episode(outcome, ("operator",))


def replay_targets(
    env: TaskEnv,
    init: dict,
    targets: np.ndarray,
    *,
    gains: ImpedanceCfg = ImpedanceCfg(),
    camera=None,
    settle_s: float = 0.5,
) -> Episode:
    """Stage 2: reset to `init`, track `targets` (T, n, 3) at 30 Hz with the impedance
    controller, robot only; hold the last target for `settle_s`. Divergence ends the
    replay as a failure with the reason."""
    env.reset(init=init)
    ctl = env.use_impedance(gains)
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
    return frames.episode(outcome, ("targets",))
