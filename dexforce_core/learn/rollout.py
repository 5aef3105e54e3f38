"""Closed-loop rollouts of a policy in a task scene.

The policy sees observations at 10 Hz (every `stride` 30 Hz frames), outputs a chunk of
fingertip targets, and the first `n_action_steps` are executed, each held for one
10 Hz step, by the impedance controller; every 30 Hz frame is recorded.
`policy_rollouts` steps several rollouts in lockstep and plans for them in one batch.
"""

from __future__ import annotations

import collections

import numpy as np
import torch

from dexforce_core.constants import FRAME_HZ
from dexforce_core.errors import SimulationDivergedError
from dexforce_core.hand import WristCamera
from dexforce_core.learn import features
from dexforce_core.learn.data import primary_object
from dexforce_core.learn.dataset import DatasetCfg
from dexforce_core.learn.policy import DiffusionPolicy
from dexforce_core.pipeline.episodes import Episode, FrameCollector
from dexforce_core.tasks import Outcome, TaskEnv


class PolicyActor:
    """Turns raw 10 Hz observations into executed targets (obs history + action queue)."""

    def __init__(self, policy: DiffusionPolicy, cfg: DatasetCfg, n_fingers: int, seed: int = 0):
        self.policy, self.cfg = policy, cfg
        self.fingers = list(cfg.fingers) if cfg.fingers is not None else list(range(n_fingers))
        self.history: collections.deque[dict] = collections.deque(maxlen=cfg.n_obs_steps)
        self.queue: collections.deque[np.ndarray] = collections.deque()
        self.generator = torch.Generator().manual_seed(seed)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Observation of this 10 Hz step -> targets (n, 3) to hold until the next one."""
        if self.observe(obs):
            plan_together([self])
        return self.next_targets()

    def observe(self, obs: dict[str, np.ndarray]) -> bool:
        """Add this step's observation; True when the action queue needs a new plan."""
        self.history.append(obs)
        while len(self.history) < self.cfg.n_obs_steps:
            self.history.appendleft(self.history[0])  # pad the start by repeating
        return not self.queue

    def next_targets(self) -> np.ndarray:
        return self.queue.popleft().reshape(len(self.fingers), 3)

    def plan_input(self) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        """The policy's inputs for a plan from the history (batch 1), and its noise
        `(1, horizon, Da)` drawn from this actor's generator."""
        ep = {k: np.stack([h[k] for h in self.history]) for k in self.history[0]}
        ep["t"] = np.arange(len(self.history), dtype=float)
        state = features.state_features(
            ep, self.cfg.obs, self.fingers, self.cfg.contact_threshold_n, self.cfg.goal
        )
        obs = {"state": torch.from_numpy(state)[None]}
        if self.cfg.uses_image:
            img = torch.from_numpy(ep["image"]).permute(0, 3, 1, 2).float() / 255.0
            obs["image"] = img[None]
        pcfg = self.policy.cfg
        noise = torch.randn((1, pcfg.horizon, pcfg.action_dim), generator=self.generator)
        return obs, noise

    def accept(self, action: np.ndarray) -> None:
        """Queue a plan's actions `(Ta, Da)`."""
        self.queue.extend(action)


def plan_together(actors: list[PolicyActor]) -> None:
    """One batched `predict_action` for every actor that needs a plan (they share a
    policy); each keeps its own noise, so a plan does not depend on its batch-mates."""
    inputs = [a.plan_input() for a in actors]
    obs = {k: torch.cat([o[k] for o, _ in inputs]) for k in inputs[0][0]}
    noise = torch.cat([n for _, n in inputs])
    with torch.inference_mode():
        action = actors[0].policy.predict_action(obs, noise=noise)["action"]
    for actor, row in zip(actors, action.cpu().numpy().astype(np.float64), strict=True):
        actor.accept(row)


class _Rollout:
    """One rollout's state while it runs: scene, controller, camera, frames, actor."""

    def __init__(
        self, env: TaskEnv, policy: DiffusionPolicy, cfg: DatasetCfg, seed: int, extra_s: float
    ) -> None:
        env.reset(seed=seed)
        self.env, self.cfg = env, cfg
        self.ctl = env.use_impedance()
        self.camera = WristCamera(env.model, env.info.image_size) if cfg.uses_image else None
        self.frames = FrameCollector(env, self.camera)
        self.actor = PolicyActor(policy, cfg, len(env.info.fingers), seed)
        self.obj = primary_object(env.info.name)
        self.goal = env.task.goal(env.init)
        self.n_steps = int(round((env.task.episode_s(env.init) + extra_s) * FRAME_HZ / cfg.stride))
        self.outcome: Outcome | None = None

    def observe(self) -> bool:
        """Sense this 10 Hz step; True when the actor needs a plan."""
        sensed = self.env.sense()
        obs = {"x_o": sensed["x_o"], "f": sensed["f"], "moment": sensed["moment"]}
        if self.obj is not None:
            pos, quat = self.env.object_poses()[self.obj]
            obs["object_pose"] = np.concatenate([pos, quat])
        if self.goal is not None:
            obs["goal"] = self.goal
        if self.camera is not None:
            obs["image"] = self.camera.render(self.env.data)
        return self.actor.observe(obs)

    def step(self) -> None:
        """Hold the actor's next targets for one 10 Hz step; divergence ends the rollout."""
        x_d = self.actor.next_targets()
        self.ctl.set_targets(self.env.data, x_d)
        try:
            for _ in range(self.cfg.stride):
                self.frames.add(targets=x_d)
                self.env.step_frame()
        except SimulationDivergedError as exc:
            self.outcome = Outcome("failure", f"simulation diverged: {exc}")

    def episode(self) -> Episode:
        if self.camera is not None:
            self.camera.close()
            self.camera = None
        if self.outcome is None:
            try:
                self.outcome = self.env.outcome()
            except SimulationDivergedError as exc:
                self.outcome = Outcome("failure", f"simulation diverged: {exc}")
        return self.frames.episode(self.outcome)


def policy_rollout(
    env: TaskEnv, policy: DiffusionPolicy, cfg: DatasetCfg, seed: int, extra_s: float = 1.0
) -> Episode:
    """Reset the task from `seed`, run the policy for the episode's length + `extra_s`,
    and judge the outcome. Divergence ends the rollout as a failure with the reason."""
    return policy_rollouts([env], policy, cfg, [seed], extra_s)[0]


def policy_rollouts(
    envs: list[TaskEnv],
    policy: DiffusionPolicy,
    cfg: DatasetCfg,
    seeds: list[int],
    extra_s: float = 1.0,
) -> list[Episode]:
    """`policy_rollout` for each (env, seed) pair, stepped in lockstep so that the
    policy plans for all of them in one batch (the GPU path: one inference for many
    rollouts). Each rollout keeps its own noise generator, seeded by its seed."""
    runs = [
        _Rollout(env, policy, cfg, seed, extra_s) for env, seed in zip(envs, seeds, strict=True)
    ]
    try:
        for i in range(max(r.n_steps for r in runs)):
            live = [r for r in runs if i < r.n_steps and r.outcome is None]
            planning = [r.actor for r in live if r.observe()]
            if planning:
                plan_together(planning)
            for r in live:
                r.step()
    finally:
        episodes = [r.episode() for r in runs]
    return episodes
