"""Closed-loop rollouts of a policy in a task scene.

The policy sees observations at 10 Hz (every `stride` 30 Hz frames), outputs a chunk of
fingertip targets, and the first `n_action_steps` are executed, each held for one
10 Hz step, by the impedance controller; every 30 Hz frame is recorded.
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
        self.history.append(obs)
        while len(self.history) < self.cfg.n_obs_steps:
            self.history.appendleft(self.history[0])  # pad the start by repeating
        if not self.queue:
            for a in self._plan():
                self.queue.append(a)
        return self.queue.popleft().reshape(len(self.fingers), 3)

    def _plan(self) -> np.ndarray:
        ep = {k: np.stack([h[k] for h in self.history]) for k in self.history[0]}
        ep["t"] = np.arange(len(self.history), dtype=float)
        state = features.state_features(
            ep, self.cfg.obs, self.fingers, self.cfg.contact_threshold_n, self.cfg.goal
        )
        obs = {"state": torch.from_numpy(state)[None]}
        if self.cfg.uses_image:
            img = torch.from_numpy(ep["image"]).permute(0, 3, 1, 2).float() / 255.0
            obs["image"] = img[None]
        with torch.inference_mode():
            action = self.policy.predict_action(obs, generator=self.generator)["action"]
        return action[0].cpu().numpy().astype(np.float64)


def policy_rollout(
    env: TaskEnv, policy: DiffusionPolicy, cfg: DatasetCfg, seed: int, extra_s: float = 1.0
) -> Episode:
    """Reset the task from `seed`, run the policy for the episode's length + `extra_s`,
    and judge the outcome. Divergence ends the rollout as a failure with the reason."""
    env.reset(seed=seed)
    ctl = env.use_impedance()
    camera = WristCamera(env.model, env.info.image_size) if cfg.uses_image else None
    frames = FrameCollector(env, camera)
    actor = PolicyActor(policy, cfg, len(env.info.fingers), seed)
    obj = primary_object(env.info.name)
    goal = env.task.goal(env.init)
    n_steps = int(round((env.task.episode_s(env.init) + extra_s) * FRAME_HZ / cfg.stride))
    try:
        for _ in range(n_steps):
            sensed = env.sense()
            obs = {"x_o": sensed["x_o"], "f": sensed["f"], "moment": sensed["moment"]}
            if obj is not None:
                pos, quat = env.object_poses()[obj]
                obs["object_pose"] = np.concatenate([pos, quat])
            if goal is not None:
                obs["goal"] = goal
            if camera is not None:
                obs["image"] = camera.render(env.data)
            x_d = actor.act(obs)
            ctl.set_targets(env.data, x_d)
            for _ in range(cfg.stride):
                frames.add(targets=x_d)
                env.step_frame()
        outcome = env.outcome()
    except SimulationDivergedError as exc:
        outcome = Outcome("failure", f"simulation diverged: {exc}")
    finally:
        if camera is not None:
            camera.close()
    return frames.episode(outcome)
