"""Benchmark of the diffusion policy (`run()` -> dict): training throughput, inference latency.

Configs: "state" = `state_ft` with 4 fingers (43-d state, 12-d actions);
"image" = `rgb_ft` (128x128 wrist image + 24-d force/moment, 12-d actions). Each at
U-Net down_dims 256/512/1024 (the paper's) and 64/128/256. Training: samples/s of
full optimisation steps at batch 64 (loss, backward, fused AdamW, EMA). Inference:
`predict_action` latency, batch 1, 16 DDIM steps. Times are medians over repeats
lasting `budget_s` (after a warm-up call); `*_best` are minima (the machine is shared:
the median includes waiting for a core, the minimum less so); `*_cpu*` use the
process's CPU time instead of wall time: with one torch thread that is the cost on an
idle core whatever the load (with two it also counts both threads' waiting).

"stock" rows run the same model the way the reference implementation
(real-stanford/diffusion_policy) does: PyTorch's own conv kernels (`stock_kernels()`),
the U-Net called as a module with its conditioning recomputed at each denoising step,
and `diffusers.DDIMScheduler.step`. They are measured in the same run on the same
machine, so `targets` compares like with like.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import torch
from diffusers.schedulers.scheduling_ddim import DDIMScheduler

from dexforce_core.learn import DiffusionPolicy, DiffusionPolicyCfg, Ema, MinMaxNormalizer
from dexforce_core.learn.gemm_conv import stock_kernels
from dexforce_core.learn.train import TrainCfg, make_optimizer, train_step

SIZES = {"256/512/1024": (256, 512, 1024), "64/128/256": (64, 128, 256)}
CONFIGS: dict[str, dict[str, Any]] = {
    "state": {"state_dim": 43, "action_dim": 12, "image_shape": None},
    "image": {"state_dim": 24, "action_dim": 12, "image_shape": (3, 128, 128)},
}
BATCH = 64


def run(quick: bool = False, budget_s: float = 2.0, num_threads: int | None = None) -> dict:
    """Measure every config; `quick` = small U-Net only, short budget, batch-8 image training.

    `num_threads` sets torch's thread count for the run (default: leave it as it is).
    """
    if num_threads is not None:
        torch.set_num_threads(num_threads)
    sizes = {"64/128/256": SIZES["64/128/256"]} if quick else SIZES
    budget_s = 0.3 if quick else budget_s
    result: dict = {
        "device": "cpu",
        "torch_threads": torch.get_num_threads(),
        "load_avg_1m_at_start": round(os.getloadavg()[0], 2),
        "batch": BATCH,
        "ddim_steps": 16,
    }
    for size, dims in sizes.items():
        for name, shape in CONFIGS.items():
            torch.manual_seed(0)
            policy = _policy(DiffusionPolicyCfg(down_dims=dims, **shape))
            batch_size = 8 if quick and name == "image" else BATCH
            row = _measure(policy, policy.predict_action, batch_size, budget_s)
            row["params_m"] = round(sum(p.numel() for p in policy.parameters()) / 1e6, 2)
            if batch_size != BATCH:
                row["train_batch"] = batch_size
            result[f"{name} {size}"] = row
            if name == "state":
                with stock_kernels():
                    result[f"stock {name} {size}"] = _measure(
                        policy, lambda obs, p=policy: _stock_predict(p, obs), batch_size, budget_s
                    )
    result["targets"] = _targets(result)
    return result


def _policy(cfg: DiffusionPolicyCfg) -> DiffusionPolicy:
    data = {"state": torch.randn(256, cfg.state_dim), "action": torch.randn(256, cfg.action_dim)}
    return DiffusionPolicy(cfg, MinMaxNormalizer.fit(data))


def _batch(cfg: DiffusionPolicyCfg, batch_size: int) -> dict:
    obs = {"state": torch.randn(batch_size, cfg.n_obs_steps, cfg.state_dim)}
    if cfg.image_shape is not None:
        obs["image"] = torch.rand(batch_size, cfg.n_obs_steps, *cfg.image_shape)
    return {"obs": obs, "action": torch.randn(batch_size, cfg.horizon, cfg.action_dim)}


def _measure(policy: DiffusionPolicy, predict: Callable, batch_size: int, budget_s: float) -> dict:
    batch, small = _batch(policy.cfg, batch_size), _batch(policy.cfg, 4)
    optimizer, ema = make_optimizer(policy, TrainCfg()), Ema(policy)
    policy.train()
    train_step(policy, optimizer, ema, small)  # warm-up on a small batch: image steps are long
    train_wall, train_cpu = _times(
        lambda: train_step(policy, optimizer, ema, batch), budget_s, min_repeats=1
    )
    obs = _batch(policy.cfg, 1)["obs"]
    policy.eval()
    predict(obs)
    infer_wall, infer_cpu = _times(lambda: predict(obs), budget_s, min_repeats=3)
    return {
        "train_samples_per_s": round(batch_size / _median(train_wall), 1),
        "train_samples_per_s_best": round(batch_size / min(train_wall), 1),
        "train_samples_per_cpu_s": round(batch_size / _median(train_cpu), 1),
        "inference_ms": round(1e3 * _median(infer_wall), 1),
        "inference_ms_best": round(1e3 * min(infer_wall), 1),
        "inference_cpu_ms": round(1e3 * _median(infer_cpu), 1),
    }


def _times(
    fn: Callable[[], object], budget_s: float, min_repeats: int
) -> tuple[list[float], list[float]]:
    """Wall and process-CPU seconds of calls repeated for `budget_s` (at least `min_repeats`)."""
    wall: list[float] = []
    cpu: list[float] = []
    start = time.perf_counter()
    while len(wall) < min_repeats or time.perf_counter() - start < budget_s:
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, cpu


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    return ordered[len(ordered) // 2]


@torch.no_grad()
def _stock_predict(policy: DiffusionPolicy, obs: dict) -> torch.Tensor:
    """The reference sampling loop: U-Net with full conditioning + scheduler.step per step."""
    cfg = policy.cfg
    scheduler = DDIMScheduler(
        num_train_timesteps=cfg.num_train_timesteps,
        beta_schedule=cfg.beta_schedule,
        clip_sample=cfg.clip_sample,
        prediction_type=cfg.prediction_type,
    )
    scheduler.set_timesteps(cfg.num_inference_steps)
    cond = policy.encode_obs(obs)
    x = torch.randn(cond.shape[0], cfg.horizon, cfg.action_dim)
    for t in scheduler.timesteps:
        eps = policy.unet(x, t.expand(x.shape[0]), cond)
        x = scheduler.step(eps, t, x).prev_sample
    return policy.normalizer.unnormalize("action", x)


def _targets(result: dict) -> dict:
    """The latency target (state inference <= 100 ms) and the speed-ups over the stock
    way of running the same model, measured in this run."""
    out: dict = {}
    for size in SIZES:
        ours, stock = result.get(f"state {size}"), result.get(f"stock state {size}")
        if ours is None or stock is None:
            continue
        out[f"state {size} inference <= 100 ms"] = ours["inference_ms"] <= 100.0
        out[f"state {size} train speed-up vs stock"] = round(
            ours["train_samples_per_s"] / stock["train_samples_per_s"], 2
        )
        out[f"state {size} inference speed-up vs stock"] = round(
            stock["inference_ms"] / ours["inference_ms"], 2
        )
    return out
