"""Learning from Stage-2 demonstrations: dataset windows and the normaliser."""

from dexforce_core.learn.dataset import (
    ACTION_VARIANTS,
    OBS_VARIANTS,
    DatasetCfg,
    EpisodeDataset,
    window_indices,
)
from dexforce_core.learn.normalizer import MinMaxNormalizer

__all__ = [
    "ACTION_VARIANTS",
    "OBS_VARIANTS",
    "DatasetCfg",
    "EpisodeDataset",
    "MinMaxNormalizer",
    "window_indices",
]
