"""The paper's central claim in simulation, per task.

For seeds 0..n-1: a scripted kinesthetic demo; for each successful demo a Stage-2
replay of force-informed targets (k_f 0.0045) and a replay of the observed positions
x_o (seeds in parallel on the episode pool); then the k_f sweep on the first `n_sweep`
successful demos. Prints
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
from dexforce_core.pool import open_pool
from dexforce_core.tasks import TaskEnv, get_task, task_names


def task_row(
    task: str,
    n: int = 30,
    n_sweep: int = 5,
    variant: str = "default",
    workers: int | None = None,
    backend: str | None = None,
) -> dict:
    """One task's row: seeds 0..n-1 on an episode pool, then the sweeps one by one (each
    on the pool)."""
    t0 = time.perf_counter()
    with open_pool(_init, (task, variant), workers=workers, backend=backend, items=n) as pool:
        rows = pool.map(_demo_and_replays, range(n))
    demos = [r for r in rows if r["demo"] == "success"]
    sweeps = [
        sweep_arrays(
            task, r["init"], r["x_o"], r["f"], variant=variant, workers=workers, backend=backend
        )
        for r in tqdm(demos[:n_sweep], desc=f"{task} sweeps", leave=False)
    ]
    k_min = [s["k_min"] for s in sweeps if s["default_ok"]]
    k_max = [s["k_max"] for s in sweeps if s["default_ok"]]
    n_ok = max(1, len(demos))
    return {
        "n": n,
        "demo_success": round(len(demos) / n, 3),
        "xf_success": round(sum(r["xf"] == "success" for r in demos) / n_ok, 3),
        "xo_success": round(sum(r["xo"] == "success" for r in demos) / n_ok, 3),
        "kf_min_mean": round(float(np.mean(k_min)), 5) if k_min else None,
        "kf_min_std": round(float(np.std(k_min)), 5) if k_min else None,
        "kf_max_mean": round(float(np.mean(k_max)), 5) if k_max else None,
        "kf_max_std": round(float(np.std(k_max)), 5) if k_max else None,
        "sweeps_default_ok": sum(s["default_ok"] for s in sweeps),
        "replay_force_max_n": round(max((r["f_max"] for r in demos), default=0.0), 2),
        "replay_torque_max_nm": round(max((r["tau_max"] for r in demos), default=0.0), 3),
        "seconds": round(time.perf_counter() - t0, 1),
    }


def _init(task: str, variant: str) -> TaskEnv:
    return TaskEnv(task, variant)


def _demo_and_replays(env: TaskEnv, seed: int) -> dict:
    """A scripted demo and, when it succeeds, its x_f and x_o replays (outcomes, peaks)."""
    ep = kinesthetic_demo(env, seed)
    row: dict = {"seed": seed, "demo": ep.outcome.label}
    if ep.outcome.label != "success":
        return row
    x_o, f = ep.arrays["x_o"], ep.arrays["f"]
    xf = replay_targets(env, ep.init, force_informed_targets(x_o, f, K_F_DEFAULT))
    xo = replay_targets(env, ep.init, x_o)
    row.update(
        init=ep.init, x_o=x_o, f=f, xf=xf.outcome.label, xo=xo.outcome.label,
        f_max=float(np.linalg.norm(xf.arrays["f"], axis=-1).max()),
        tau_max=float(np.abs(xf.arrays["tau"]).max()),
    )  # fmt: skip
    return row


def run(
    quick: bool = False,
    tasks: list[str] | None = None,
    n: int | None = None,
    n_sweep: int | None = None,
    variant: str = "default",
    workers: int | None = None,
    backend: str | None = None,
) -> dict:
    """Rows for `tasks` (all by default); with a `variant` other than default, the rows of
    the tasks that have it, keyed `task/variant` (a ConfigError when none has it).
    `workers`/`backend` choose the episode pool (dexforce_core.pool)."""
    n = n or (2 if quick else 30)
    n_sweep = n_sweep if n_sweep is not None else (0 if quick else 5)
    names = tasks or task_names()
    if variant != "default":
        names = [t for t in names if variant in get_task(t).info.variants]
        if not names:
            raise ConfigError(f"no benchmarked task has the variant {variant!r}")
    return {
        (t if variant == "default" else f"{t}/{variant}"): task_row(
            t, n, n_sweep, variant, workers=workers, backend=backend
        )
        for t in names
    }
