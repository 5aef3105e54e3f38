"""The paper's central claim in simulation, per task.

For seeds 0..n-1: a scripted kinesthetic demo; for each successful demo a Stage-2
replay of force-informed targets (k_f 0.0045) and a replay of the observed positions
x_o; then the k_f sweep on the first `n_sweep` successful demos. Prints
{task: {demo_success, xf_success, xo_success, kf_min_mean, kf_max_mean, ...}}.
"""

from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from dexforce_core.control import K_F_DEFAULT, force_informed_targets
from dexforce_core.errors import ConfigError
from dexforce_core.pipeline.episodes import kinesthetic_demo, replay_targets
from dexforce_core.pipeline.sweep import sweep_arrays
from dexforce_core.tasks import TaskEnv, get_task, task_names


def task_row(
    task: str, n: int = 30, n_sweep: int = 5, variant: str = "default", workers: int | None = None
) -> dict:
    env = TaskEnv(task, variant)
    t0 = time.perf_counter()
    demos, xf_ok, xo_ok, f_max, tau_max = [], 0, 0, 0.0, 0.0
    for seed in tqdm(range(n), desc=f"{task} demos+replays", leave=False):
        ep = kinesthetic_demo(env, seed)
        if ep.outcome.label != "success":
            continue
        demos.append(ep)
        x_o, f = ep.arrays["x_o"], ep.arrays["f"]
        xf = replay_targets(env, ep.init, force_informed_targets(x_o, f, K_F_DEFAULT))
        xo = replay_targets(env, ep.init, x_o)
        xf_ok += xf.outcome.label == "success"
        xo_ok += xo.outcome.label == "success"
        f_max = max(f_max, float(np.linalg.norm(xf.arrays["f"], axis=-1).max()))
        tau_max = max(tau_max, float(np.abs(xf.arrays["tau"]).max()))
    sweeps = [
        sweep_arrays(
            task, ep.init, ep.arrays["x_o"], ep.arrays["f"], variant=variant, workers=workers
        )
        for ep in tqdm(demos[:n_sweep], desc=f"{task} sweeps", leave=False)
    ]
    k_min = [s["k_min"] for s in sweeps if s["default_ok"]]
    k_max = [s["k_max"] for s in sweeps if s["default_ok"]]
    n_ok = max(1, len(demos))
    return {
        "n": n,
        "demo_success": round(len(demos) / n, 3),
        "xf_success": round(xf_ok / n_ok, 3),
        "xo_success": round(xo_ok / n_ok, 3),
        "kf_min_mean": round(float(np.mean(k_min)), 5) if k_min else None,
        "kf_min_std": round(float(np.std(k_min)), 5) if k_min else None,
        "kf_max_mean": round(float(np.mean(k_max)), 5) if k_max else None,
        "kf_max_std": round(float(np.std(k_max)), 5) if k_max else None,
        "sweeps_default_ok": sum(s["default_ok"] for s in sweeps),
        "replay_force_max_n": round(f_max, 2),
        "replay_torque_max_nm": round(tau_max, 3),
        "seconds": round(time.perf_counter() - t0, 1),
    }


def run(
    quick: bool = False,
    tasks: list[str] | None = None,
    n: int | None = None,
    n_sweep: int | None = None,
    variant: str = "default",
) -> dict:
    """Rows for `tasks` (all by default); with a `variant` other than default, the rows of
    the tasks that have it, keyed `task/variant` (a ConfigError when none has it)."""
    n = n or (2 if quick else 30)
    n_sweep = n_sweep if n_sweep is not None else (0 if quick else 5)
    names = tasks or task_names()
    if variant == "default":
        return {task: task_row(task, n, n_sweep) for task in names}
    names = [t for t in names if variant in get_task(t).info.variants]
    if not names:
        raise ConfigError(f"no benchmarked task has the variant {variant!r}")
    return {f"{t}/{variant}": task_row(t, n, n_sweep, variant) for t in names}
