"""An episode's per-frame arrays: resampling, and the action a policy predicts.

Light on purpose (numpy only): training (`learn.features`) and dataset export
(`interop.episodes`) both use these, and an export must not load torch. An episode is a
dict of arrays sampled at 30 Hz that share their first dimension T (see
`learn.features` for the keys).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from dexforce_core.kinds import Action

Episode = Mapping[str, np.ndarray]


def resample(episode: Episode, stride: int) -> dict[str, np.ndarray]:
    """Keep frames 0, stride, 2 stride, ... of every array (30 Hz -> 10 Hz for stride 3)."""
    return {key: np.asarray(value)[::stride] for key, value in episode.items()}


def action_features(episode: Episode, action: Action, fingers: Sequence[int]) -> np.ndarray:
    """Action per frame, shape `(T, 3 * n_used)` float32, flattened finger-major.

    `force_informed`: the recorded targets `x_f` at the frame; `observed`: the next
    frame's observed fingertip positions `x_o` (the last frame repeats itself).
    """
    if action == "force_informed":
        values = np.asarray(episode["targets"])[:, fingers]
    else:
        x_o = np.asarray(episode["x_o"])[:, fingers]
        values = np.concatenate([x_o[1:], x_o[-1:]], axis=0)
    return values.reshape(len(values), -1).astype(np.float32)
