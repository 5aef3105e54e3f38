"""The DexForce pipeline: Stage-1 collection, Stage-2 replay, the k_f sweep and recommendation."""

from dexforce_core.pipeline.batch import replay_all, replay_job
from dexforce_core.pipeline.episodes import (
    Episode,
    FrameCollector,
    kinesthetic_demo,
    replay_targets,
)
from dexforce_core.pipeline.files import Demo, check_replayable, load_demo, write_episode
from dexforce_core.pipeline.recommend import recommend
from dexforce_core.pipeline.stages import collect, replay, sweep
from dexforce_core.pipeline.sweep import K_F_CAP, K_F_STEP, sweep_arrays

__all__ = [
    "K_F_CAP",
    "K_F_STEP",
    "Demo",
    "Episode",
    "check_replayable",
    "FrameCollector",
    "collect",
    "kinesthetic_demo",
    "load_demo",
    "recommend",
    "replay",
    "replay_all",
    "replay_job",
    "replay_targets",
    "sweep",
    "sweep_arrays",
    "write_episode",
]
