"""Data-parallel training: 2 gloo ranks on CPU must equal one process that averages the same
two shards' gradients; calling the inner module (no gradient sync) must not."""

from __future__ import annotations

import json
import math

import pytest
import torch
import torch.multiprocessing as tmp
from safetensors.torch import load_file

from dexforce_core.errors import ConfigError
from dexforce_core.learn import DiffusionPolicy, MinMaxNormalizer, load_policy
from dexforce_core.learn.distributed import noise_seed
from dexforce_core.learn.runs import train_policy
from dexforce_core.learn.train import lr_at, make_optimizer
from dexforce_core.pipeline import collect, replay
from dexforce_core.recording import catalog

from .ddp_ranks import STOP_AFTER, dataset_and_cfgs, run_rank

WORLD = 2


@pytest.fixture(scope="module")
def ranks_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("ddp")
    tmp.spawn(run_rank, args=(WORLD, str(out / "init"), str(out)), nprocs=WORLD, join=True)
    return out


def reference_weights() -> dict[str, torch.Tensor]:
    """One process, one epoch: per global batch, each rank's slice with that rank's noise
    stream and loss weight (slice share x world), the gradients averaged over the ranks
    (as DDP does: each divided by the world size, then summed), one AdamW step."""
    dataset, pcfg, cfg = dataset_and_cfgs()
    torch.manual_seed(cfg.seed)
    policy = DiffusionPolicy(pcfg, MinMaxNormalizer.fit(dataset.normalizer_data()))
    optimizer = make_optimizer(policy, cfg)
    params = [p for p in policy.parameters() if p.requires_grad]
    policy.train()
    torch.manual_seed(cfg.seed * 1_000_003)
    order = torch.randperm(len(dataset))
    streams = []
    for rank in range(WORLD):
        torch.manual_seed(noise_seed(cfg.seed, 0, rank))
        streams.append(torch.get_rng_state())
    total = math.ceil(len(dataset) / cfg.batch_size)
    for step, start in enumerate(range(0, len(order), cfg.batch_size)):
        batch = order[start : start + cfg.batch_size]
        mean = [torch.zeros_like(p) for p in params]
        for rank, mine in enumerate(torch.tensor_split(batch, WORLD)):
            torch.set_rng_state(streams[rank])
            policy.zero_grad(set_to_none=True)
            weight = len(mine) * WORLD / len(batch)
            (policy.compute_loss(dataset.get_batch(mine)) * weight).backward()
            streams[rank] = torch.get_rng_state()
            for m, p in zip(mean, params, strict=True):
                m += p.grad / WORLD
        for p, m in zip(params, mean, strict=True):
            p.grad = m
        for group in optimizer.param_groups:
            group["lr"] = lr_at(step, cfg, total)
        optimizer.step()
    return {k: v.detach() for k, v in policy.state_dict().items()}


def _max_diff(a: dict, b: dict) -> float:
    return max(float((a[k] - b[k]).abs().max()) for k in a)


def test_two_ranks_equal_one_process_averaging_their_shards(ranks_out) -> None:
    reference = reference_weights()
    for rank in range(WORLD):
        ddp = load_file(str(ranks_out / f"wrapper-rank{rank}.safetensors"))
        assert _max_diff(ddp, reference) <= 1e-6
    dataset, pcfg, cfg = dataset_and_cfgs()  # the weights moved: the check is not vacuous
    torch.manual_seed(cfg.seed)
    initial = DiffusionPolicy(pcfg, MinMaxNormalizer.fit(dataset.normalizer_data()))
    assert _max_diff(reference, initial.state_dict()) > 1e-4


def test_negative_control_the_inner_module_skips_the_sync_and_diverges(ranks_out) -> None:
    reference = reference_weights()
    inner = [load_file(str(ranks_out / f"inner-rank{r}.safetensors")) for r in range(WORLD)]
    assert _max_diff(inner[0], reference) > 1e-4
    assert _max_diff(inner[0], inner[1]) > 1e-4  # each rank learnt from its own shard only


def test_a_stop_on_one_rank_stops_every_rank_and_only_rank_0_saves(ranks_out) -> None:
    results = [json.loads((ranks_out / f"stop-rank{r}.json").read_text()) for r in range(WORLD)]
    assert results == [{"step": STOP_AFTER, "stopped": True}] * WORLD
    assert (ranks_out / "stop-0" / "model.safetensors").is_file()
    assert not (ranks_out / "stop-1").exists()


def test_train_policy_nproc_2_runs_torchrun(tmp_path) -> None:
    """`dexforce train --nproc 2` / the train job's `nproc`: torchrun, 2 gloo ranks."""
    (demo,) = collect("slide_cube", 1, 0, tmp_path, workers=1)["recordings"]
    assert replay(demo, tmp_path)["outcome"] == "success"
    run = tmp_path / "policies" / "ddp"
    reports: list[tuple[float, str]] = []
    summary = train_policy(
        catalog.find(tmp_path, "slide_cube", stage="replay"), run, nproc=2, epochs=2,
        size="tiny", batch_size=8, progress=lambda f, m: reports.append((f, m)),
    )  # fmt: skip
    assert summary["nproc"] == 2 and summary["epochs"] == 2 and summary["episodes"] == 1
    assert reports and reports[-1][0] == 1.0 and "epoch=2/2" in reports[-1][1]  # rank 0's
    assert load_policy(run).cfg.down_dims == (64, 128)
    assert json.loads((run / "metrics.json").read_text())["epochs"][-1]["epoch"] == 2
    assert not (run / ".torchrun-args.json").exists()
    # Resumed on 2 ranks: the step count and the epochs go on from the checkpoint.
    more = train_policy(
        catalog.find(tmp_path, "slide_cube", stage="replay"), run, nproc=2, epochs=3,
        size="tiny", batch_size=8, resume=True,
    )  # fmt: skip
    assert more["epochs"] == 3 and more["steps"] == summary["steps"] * 3 // 2
    assert json.loads((run / "metrics.json").read_text())["epochs"][-1]["epoch"] == 3
    with pytest.raises(ConfigError, match="nproc"):
        train_policy([], run, nproc=0)
