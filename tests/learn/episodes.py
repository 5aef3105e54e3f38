"""Hand-made episodes whose values encode their frame index, so windows can be checked exactly."""

from __future__ import annotations

import numpy as np


def make_episode(
    n_frames: int = 30, n_fingers: int = 4, image_hw: int | None = None, seed: int = 0
) -> dict[str, np.ndarray]:
    """A 30 Hz episode: `x_o[t, i, :] = t + i / 10` (m), `f` = 1 N on finger 0 at odd t."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames)
    finger = np.arange(n_fingers) / 10.0
    x_o = np.repeat((t[:, None] + finger[None, :])[:, :, None], 3, axis=2)
    f = np.zeros((n_frames, n_fingers, 3))
    f[1::2, 0, 2] = 1.0
    episode = {
        "t": t / 30.0,
        "x_o": x_o,
        "f": f,
        "moment": rng.normal(size=(n_frames, n_fingers, 3)) * 0.01,
        "contact": np.linalg.norm(f, axis=-1) > 0,
        "targets": x_o + 0.0045 * f,
        "object_pose": np.concatenate([x_o[:, 0], np.tile([1.0, 0, 0, 0], (n_frames, 1))], axis=1),
    }
    if image_hw is not None:
        episode["image"] = rng.integers(0, 256, (n_frames, image_hw, image_hw, 3), dtype=np.uint8)
    return episode


def smooth_episode(n_frames: int = 120, seed: int = 0, image_hw: int | None = None) -> dict:
    """A smooth random trajectory, closer to a demonstration (for training tests)."""
    episode = make_episode(n_frames, image_hw=image_hw, seed=seed)
    rng = np.random.default_rng(seed)
    phase = np.linspace(0, 2 * np.pi, n_frames)[:, None, None]
    episode["x_o"] = 0.05 * np.sin(phase + rng.uniform(0, 6, size=(1, 4, 3)))
    episode["targets"] = episode["x_o"] + 0.0045 * episode["f"]
    return episode
