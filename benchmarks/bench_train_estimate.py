"""Training throughput per model size, the numbers behind the Train tab's time estimate.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_train_estimate.py [--budget-s 3]

For each size in `dexforce_core.learn.policy.SIZES` and each kind of observation
(slide_cube's `state_ft`: 43-d state; `rgb_ft`: a 128x128 wrist image + 6-d forces,
one finger), the samples per second of full optimisation steps at batch 64 (loss,
backward, fused AdamW, EMA), median over `budget_s`; then the estimate's table
(`dexforce_core.train_estimate.SAMPLES_PER_S`) and the ratio measured / table. Last
line: JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import torch

from dexforce_core.learn import DiffusionPolicy, DiffusionPolicyCfg, Ema, MinMaxNormalizer
from dexforce_core.learn.train import TrainCfg, make_optimizer, train_step
from dexforce_core.train_estimate import BATCH, SAMPLES_PER_S

SHAPES = {
    "state": {"state_dim": 43, "action_dim": 12, "image_shape": None},
    "image": {"state_dim": 6, "action_dim": 3, "image_shape": (3, 128, 128)},
}


def samples_per_s(size: str, kind: str, budget_s: float) -> float:
    torch.manual_seed(0)
    cfg = DiffusionPolicyCfg.of_size(size, **SHAPES[kind])  # type: ignore[arg-type]
    data = {"state": torch.randn(256, cfg.state_dim), "action": torch.randn(256, cfg.action_dim)}
    policy = DiffusionPolicy(cfg, MinMaxNormalizer.fit(data))
    obs = {"state": torch.randn(BATCH, cfg.n_obs_steps, cfg.state_dim)}
    if cfg.image_shape is not None:
        obs["image"] = torch.rand(BATCH, cfg.n_obs_steps, *cfg.image_shape)
    batch = {"obs": obs, "action": torch.randn(BATCH, cfg.horizon, cfg.action_dim)}
    optimizer, ema = make_optimizer(policy, TrainCfg()), Ema(policy)
    policy.train()
    train_step(policy, optimizer, ema, batch)  # warm-up
    times: list[float] = []
    start = time.perf_counter()
    while not times or time.perf_counter() - start < budget_s:
        t0 = time.perf_counter()
        train_step(policy, optimizer, ema, batch)
        times.append(time.perf_counter() - t0)
    return BATCH / sorted(times)[len(times) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget-s", type=float, default=3.0)
    parser.add_argument(
        "--threads", type=int, default=None, help="torch threads (default: torch's)"
    )
    args = parser.parse_args()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    result: dict = {"load_avg_1m_at_start": round(os.getloadavg()[0], 2), "batch": BATCH,
                    "torch_threads": torch.get_num_threads()}  # fmt: skip
    for (size, kind), table in SAMPLES_PER_S.items():
        measured = samples_per_s(size, kind, args.budget_s)
        result[f"{size} {kind}"] = {
            "samples_per_s": round(measured, 1),
            "table": table,
            "measured_over_table": round(measured / table, 2),
        }
        print(f"{size:6s} {kind:6s} {measured:8.1f} samples/s (table {table})", flush=True)
    result["load_avg_1m_at_end"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
