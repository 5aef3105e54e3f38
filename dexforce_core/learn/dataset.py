"""Diffusion-Policy training windows over in-memory episodes.

Windows follow Diffusion Policy's `SequenceSampler`: with `pad_before = To - 1` and
`pad_after = Ta - 1`, an episode of length L (after resampling) yields windows that
start at every `s` in `[-pad_before, L - horizon + pad_after]`, and window frame `j`
is episode frame `clip(s + j, 0, L - 1)`; i.e. edges are padded by repeating the
first and last frames. An episode gives `L - horizon + pad_before + pad_after + 1`
windows (none when that is <= 0). Losses are not masked on padded frames.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import Dataset

from dexforce_core.constants import CONTACT_THRESHOLD_N
from dexforce_core.errors import ConfigError
from dexforce_core.kinds import ACTIONS, OBSERVATIONS, Action, Observation
from dexforce_core.learn import features
from dexforce_core.validate import check_int, choice, finite_float

OBS_VARIANTS = OBSERVATIONS
ACTION_VARIANTS = ACTIONS


@dataclass(frozen=True)
class DatasetCfg:
    """Which observations and actions to train on and how to cut windows.

    `stride` resamples the 30 Hz recordings (3 -> 10 Hz); `fingers` selects the used
    fingers by index (None = all); `contact_threshold_n` defines binary contact.
    """

    obs: Observation = "state_ft"
    action: Action = "force_informed"
    horizon: int = 16
    n_obs_steps: int = 2
    n_action_steps: int = 8
    stride: int = 3
    fingers: tuple[int, ...] | None = None
    contact_threshold_n: float = CONTACT_THRESHOLD_N
    goal: bool = True

    def __post_init__(self) -> None:
        choice("obs variant", self.obs, OBS_VARIANTS)
        choice("action variant", self.action, ACTION_VARIANTS)
        check_int("horizon", self.horizon, lo=1)
        check_int("n_obs_steps", self.n_obs_steps, lo=1, hi=self.horizon)
        check_int("n_action_steps", self.n_action_steps, lo=1, hi=self.horizon)
        check_int("stride", self.stride, lo=1)
        if self.n_obs_steps + self.n_action_steps - 1 > self.horizon:
            raise ConfigError(
                f"n_obs_steps + n_action_steps - 1 = {self.n_obs_steps + self.n_action_steps - 1}"
                f" exceeds horizon {self.horizon}; allowed: <= horizon"
            )
        if self.fingers is not None:
            if not isinstance(self.fingers, tuple) or not self.fingers:
                raise ConfigError("fingers must be None or a non-empty tuple of finger indices")
            for i in self.fingers:
                check_int("finger index", i, lo=0)
            if len(set(self.fingers)) != len(self.fingers):
                raise ConfigError(f"fingers must be distinct, got {self.fingers}")
        finite_float("contact_threshold_n", self.contact_threshold_n, lo=0.0)
        if not isinstance(self.goal, bool):
            raise ConfigError(f"goal must be true or false, got {self.goal!r}")

    @property
    def uses_image(self) -> bool:
        return self.obs.startswith("rgb")

    @property
    def pad_before(self) -> int:
        return self.n_obs_steps - 1

    @property
    def pad_after(self) -> int:
        return self.n_action_steps - 1


def window_indices(
    lengths: Sequence[int], horizon: int, pad_before: int, pad_after: int
) -> np.ndarray:
    """Global frame index of every window frame, shape `(W, horizon)` int64.

    Episodes are laid end to end (episode k starts at `sum(lengths[:k])`); see the
    module docstring for the padding rule.
    """
    rows = [np.zeros((0, horizon), dtype=np.int64)]
    offset = 0
    for length in lengths:
        starts = np.arange(-pad_before, length - horizon + pad_after + 1)
        local = np.clip(starts[:, None] + np.arange(horizon)[None, :], 0, length - 1)
        rows.append(offset + local)
        offset += length
    return np.concatenate(rows).astype(np.int64)


class EpisodeDataset(Dataset):
    """All episodes' features, resampled and held in memory, plus the window table.

    Item `i` is `dict(obs={"state": (To, Ds) float32, "image": (To, 3, H, W) float32
    in [0, 1] (image variants only)}, action=(horizon, Da) float32)`, unnormalised.
    """

    def __init__(self, episodes: Sequence[features.Episode], cfg: DatasetCfg) -> None:
        if not isinstance(cfg, DatasetCfg):
            raise ConfigError(f"cfg must be a DatasetCfg, got {type(cfg).__name__}")
        if len(episodes) == 0:
            raise ConfigError("need at least one episode to build a dataset")
        self.cfg = cfg
        states, actions, images, lengths = [], [], [], []
        for k, raw in enumerate(episodes):
            ep = features.resample(raw, cfg.stride)
            try:
                features.episode_length(ep, features.needed_keys(cfg.obs, cfg.action))
            except ConfigError as exc:
                raise ConfigError(f"episode {k}: {exc}") from None
            fingers = self._fingers(ep["x_o"].shape[1], k)
            states.append(
                features.state_features(ep, cfg.obs, fingers, cfg.contact_threshold_n, cfg.goal)
            )
            actions.append(features.action_features(ep, cfg.action, fingers))
            images += [ep["image"]] if cfg.uses_image else []
            lengths.append(len(ep["t"]))
        self._check_same_dims(states, actions, images)
        self.state = torch.from_numpy(np.concatenate(states))
        self.action = torch.from_numpy(np.concatenate(actions))
        self.image = torch.from_numpy(np.concatenate(images)) if images else None
        self.episode_lengths = tuple(lengths)
        self.windows = torch.from_numpy(
            window_indices(lengths, cfg.horizon, cfg.pad_before, cfg.pad_after)
        )
        if len(self.windows) == 0:
            raise ConfigError(
                f"episodes are too short for one window: lengths {lengths} at stride"
                f" {cfg.stride}; need >= {cfg.horizon - cfg.pad_before - cfg.pad_after} frames"
            )

    def _fingers(self, n_fingers: int, k: int) -> list[int]:
        fingers = self.cfg.fingers if self.cfg.fingers is not None else range(n_fingers)
        if max(fingers) >= n_fingers:
            raise ConfigError(f"episode {k} has {n_fingers} fingers; fingers={self.cfg.fingers}")
        return list(fingers)

    @staticmethod
    def _check_same_dims(states: list, actions: list, images: list) -> None:
        for name, arrays in (("state", states), ("action", actions), ("image", images)):
            shapes = {a.shape[1:] for a in arrays}
            if len(shapes) > 1:
                raise ConfigError(f"episodes disagree on {name} shape: {sorted(shapes)}")

    @property
    def state_dim(self) -> int:
        return self.state.shape[1]

    @property
    def action_dim(self) -> int:
        return self.action.shape[1]

    @property
    def image_shape(self) -> tuple[int, int, int] | None:
        """`(3, H, W)` of the images, or None for state variants."""
        if self.image is None:
            return None
        return (3, self.image.shape[1], self.image.shape[2])

    def normalizer_data(self) -> dict[str, torch.Tensor]:
        """Every frame's state `(N, Ds)` and action `(N, Da)`, to fit the normaliser."""
        return {"state": self.state, "action": self.action}

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, index: int) -> dict:
        batch = self.get_batch(torch.tensor([index]))
        return {
            "obs": {k: v[0] for k, v in batch["obs"].items()},
            "action": batch["action"][0],
        }

    def get_batch(self, indices: torch.Tensor) -> dict:
        """Gather windows `indices` `(B,)` at once: obs `(B, To, ...)`, action `(B, horizon, Da)`.

        Images come out as a channels-last view `(B, To, 3, H, W)` of float values in [0, 1].
        """
        frames = self.windows[indices]
        obs_frames = frames[:, : self.cfg.n_obs_steps]
        obs = {"state": self.state[obs_frames]}
        if self.image is not None:
            obs["image"] = self.image[obs_frames].permute(0, 1, 4, 2, 3).float().div_(255.0)
        return {"obs": obs, "action": self.action[frames]}
