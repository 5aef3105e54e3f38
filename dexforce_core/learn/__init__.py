"""Learning from Stage-2 demonstrations: dataset windows, normaliser and networks."""

from dexforce_core.learn.dataset import (
    ACTION_VARIANTS,
    OBS_VARIANTS,
    DatasetCfg,
    EpisodeDataset,
    window_indices,
)
from dexforce_core.learn.normalizer import MinMaxNormalizer
from dexforce_core.learn.resnet import CropAugment, ResNet18
from dexforce_core.learn.unet import ConditionalUnet1D

__all__ = [
    "ACTION_VARIANTS",
    "OBS_VARIANTS",
    "ConditionalUnet1D",
    "CropAugment",
    "DatasetCfg",
    "EpisodeDataset",
    "MinMaxNormalizer",
    "ResNet18",
    "window_indices",
]
