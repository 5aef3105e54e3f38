"""What each rank of the DDP test runs (in processes that torch.multiprocessing spawns)."""

from __future__ import annotations

import importlib
import json
import os
from pathlib import Path

import torch
import torch.distributed as tdist
from safetensors.torch import save_file

from dexforce_core.learn import DatasetCfg, DiffusionPolicyCfg, EpisodeDataset, TrainCfg

from .episodes import smooth_episode

STOP_AFTER = 2
train_mod = importlib.import_module("dexforce_core.learn.train")  # the package exports `train`


def dataset_and_cfgs(epochs: int = 1) -> tuple[EpisodeDataset, DiffusionPolicyCfg, TrainCfg]:
    """66 windows at batch 25: global batches of 25, 25, 16 (rank slices 13/12, 13/12, 8/8)."""
    dataset = EpisodeDataset([smooth_episode(seed=0), smooth_episode(seed=1)], DatasetCfg())
    pcfg = DiffusionPolicyCfg.tiny(dataset.state_dim, dataset.action_dim)
    tcfg = TrainCfg(epochs=epochs, batch_size=25, lr=1e-3, warmup_steps=0, seed=3)
    return dataset, pcfg, tcfg


def run_rank(rank: int, world: int, init_file: str, out: str) -> None:
    """Three runs in one process group: DDP as `train` does it, the negative control
    (the loss from the inner module), and a stop that only rank 1 asks for."""
    os.environ.setdefault("GLOO_SOCKET_IFNAME", "lo")
    torch.set_num_threads(1)
    tdist.init_process_group("gloo", init_method=f"file://{init_file}", rank=rank,
                             world_size=world)  # fmt: skip
    try:
        out_dir = Path(out)
        dataset, pcfg, tcfg = dataset_and_cfgs()
        for mode in ("wrapper", "inner"):
            run = train_mod._setup(dataset, pcfg, None, tcfg, out_dir / f"{mode}-{rank}", False)
            if mode == "inner":
                run.model = run.model.module  # calls compute_loss past DDP: no gradient sync
            train_mod._run_epoch(run, None, None)
            weights = {k: v.contiguous() for k, v in run.policy.state_dict().items()}
            save_file(weights, str(out_dir / f"{mode}-rank{rank}.safetensors"))
        steps = {"n": 0}

        def rank1_stops() -> bool:
            steps["n"] += 1
            return rank == 1 and steps["n"] >= STOP_AFTER

        _, _, three_epochs = dataset_and_cfgs(epochs=3)
        result = train_mod.train(dataset, pcfg, None, three_epochs, out_dir / f"stop-{rank}",
                                 should_stop=rank1_stops)  # fmt: skip
        (out_dir / f"stop-rank{rank}.json").write_text(
            json.dumps({"step": result.step, "stopped": result.stopped})
        )
    finally:
        tdist.destroy_process_group()
