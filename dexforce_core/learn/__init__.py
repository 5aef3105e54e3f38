"""Learning from Stage-2 demonstrations: dataset windows, normaliser, Diffusion Policy, training.

dataset = EpisodeDataset(episodes, DatasetCfg(obs="state_ft", action="force_informed"))
cfg = DiffusionPolicyCfg(dataset.state_dim, dataset.action_dim, dataset.image_shape)
train(dataset, cfg, dataset.cfg, TrainCfg(epochs=100), "recordings/policies/run1")
policy = load_policy("recordings/policies/run1")      # EMA weights, eval mode
policy.predict_action(obs)["action"]                  # (B, 8, Da) fingertip targets
"""

from dexforce_core.learn.checkpoint import load_policy, read_config, save_checkpoint
from dexforce_core.learn.dataset import (
    ACTION_VARIANTS,
    OBS_VARIANTS,
    DatasetCfg,
    EpisodeDataset,
    window_indices,
)
from dexforce_core.learn.ema import Ema, EmaCfg
from dexforce_core.learn.normalizer import MinMaxNormalizer
from dexforce_core.learn.policy import DiffusionPolicy, DiffusionPolicyCfg
from dexforce_core.learn.resnet import CropAugment, ResNet18
from dexforce_core.learn.train import TrainCfg, TrainResult, lr_at, train
from dexforce_core.learn.unet import ConditionalUnet1D

__all__ = [
    "ACTION_VARIANTS",
    "OBS_VARIANTS",
    "ConditionalUnet1D",
    "CropAugment",
    "DatasetCfg",
    "DiffusionPolicy",
    "DiffusionPolicyCfg",
    "Ema",
    "EmaCfg",
    "EpisodeDataset",
    "MinMaxNormalizer",
    "ResNet18",
    "TrainCfg",
    "TrainResult",
    "load_policy",
    "lr_at",
    "read_config",
    "save_checkpoint",
    "train",
    "window_indices",
]
