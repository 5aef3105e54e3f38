"""The DexForce pipeline: Stage-1 collection, Stage-2 replay, the k_f sweep."""

from dexforce_core.pipeline.episodes import Episode, kinesthetic_demo, replay_targets, smooth_path
from dexforce_core.pipeline.files import load_demo, new_id, write_episode
from dexforce_core.pipeline.stages import TARGET_KINDS, collect, replay, sweep
from dexforce_core.pipeline.sweep import K_F_CAP, K_F_STEP, sweep_arrays

__all__ = [
    "K_F_CAP",
    "K_F_STEP",
    "TARGET_KINDS",
    "Episode",
    "collect",
    "kinesthetic_demo",
    "load_demo",
    "new_id",
    "replay",
    "replay_targets",
    "smooth_path",
    "sweep",
    "sweep_arrays",
    "write_episode",
]
