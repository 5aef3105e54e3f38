"""`dexforce bench scale`: episodes on 1 and 2 workers, local and Ray, and 2-rank training.

Prints (as JSON, `run()`):
- `sweep`: the slide_cube k_f sweep (demo seed 0, step 0.0001) with 1 and 2 workers on
  the local pool and on a local Ray; seconds, `busy_fraction` (worker-seconds spent in
  replays / (workers x wall)) and replays run speculatively and dropped;
- `sweep_suspects`, measured before the fix and kept as a check: pool start-up
  (spawned vs forked workers, until each has answered once), the per-worker scene
  compile (cold in a spawned process, in a forked one), and the batch-wise walk of the
  old sweep (batches of `workers` replays, each waiting for its slowest) on the same pool;
- `evaluate`: 30 rollouts of a (barely trained) small state_ft policy, same setups;
- `speedup` per backend: 1-worker seconds / 2-worker seconds, and that over the ideal 2;
  for the sweep also `of_ideal_cpu_est`, what an idle machine would show: the 2-worker
  busy fraction x (1-worker replay CPU / 2-worker replay CPU). On a machine whose load
  exceeds its cores a second worker gets no second core, and the wall figures say so;
- `ray_task_overhead_ms`: an empty task's round trip, one at a time and in a stream of
  many, and per pool item;
- `train`: samples/s of 1 process (1 and 2 torch threads) and 2 gloo ranks (1 thread
  each) on the same Stage-2 replays.
The machine may be shared: every figure comes with the 1-minute load average around it.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing as mp
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dexforce_core import raycluster
from dexforce_core.control import K_F_DEFAULT
from dexforce_core.kinds import ModelSize
from dexforce_core.learn.runs import evaluate, train_policy
from dexforce_core.pipeline import collect, load_demo, replay_all, sweep
from dexforce_core.pipeline.files import Demo
from dexforce_core.pipeline.sweep import _init, _trial, grid
from dexforce_core.pool import EpisodePool, local_cpus, open_pool
from dexforce_core.tasks import TaskEnv

TASK = "slide_cube"
SETUPS = (("local", 1), ("local", 2), ("ray", 1), ("ray", 2))
PING_S = 0.2
"""How long the start-up probe's item keeps a worker busy (so each worker gets one)."""
_spawned: dict = {}


def run(quick: bool = False) -> dict:
    """Every measurement above; `quick` = coarse sweep, 4 rollouts, tiny model (CI smoke)."""
    step, n_eval = (0.002, 4) if quick else (0.0001, 30)
    out: dict[str, Any] = {"task": TASK, "cpus": local_cpus(), "load_avg_at_start": _load()}
    with tempfile.TemporaryDirectory(prefix="dexforce-bench-scale-") as tmp:
        data = Path(tmp)
        demos = collect(TASK, 2, 0, data, workers=1)["recordings"]
        demo = load_demo(demos[0])
        out["sweep_suspects"] = _suspects(demo, step)
        sweep_rows: dict[str, dict] = {}
        eval_rows: dict[str, dict] = {}
        local, on_ray = SETUPS[:2], SETUPS[2:]
        # The local pool first, before Ray starts: an idle local cluster's processes
        # take CPU of their own, which measured the local pool 0.74 of ideal beside it
        # and 0.99 alone on the same machine.
        for b, w in local:
            sweep_rows[f"{b} x{w}"] = _sweep(demos[0], step, w, b)
        replays = [r["recording"] for r in replay_all(demos, data, workers=1)["replays"]]
        size: ModelSize = "tiny" if quick else "small"
        train_policy(replays, data / "policies" / "bench", epochs=1, size=size)
        for b, w in local:
            eval_rows[f"{b} x{w}"] = _evaluate(data, n_eval, w, b)
        t = time.perf_counter()
        raycluster.connect(log_to_driver=False)
        out["ray_start_s"] = round(time.perf_counter() - t, 2)
        _warm_ray()
        for b, w in on_ray:
            sweep_rows[f"{b} x{w}"] = _sweep(demos[0], step, w, b)
            eval_rows[f"{b} x{w}"] = _evaluate(data, n_eval, w, b)
        out["sweep"], out["evaluate"] = sweep_rows, eval_rows
        out["speedup"] = {k: _speedup(out[k]) for k in ("sweep", "evaluate")}
        out["ray_task_overhead_ms"] = _ray_overhead()
        raycluster.shutdown()
        out["train"] = _train_rates(replays, data, size, epochs=2 if quick else 4)
    out["load_avg_at_end"] = _load()
    return out


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def _timed(fn: Callable[[], Any]) -> tuple[Any, dict]:
    load, t = _load(), time.perf_counter()
    value = fn()
    return value, {"seconds": round(time.perf_counter() - t, 2), "load_avg": [load, _load()]}


def _sweep(recording: Path, step: float, workers: int, backend: str) -> dict:
    result, row = _timed(lambda: sweep(recording, workers=workers, backend=backend, step=step))
    row.update(
        trials=len(result["trials"]), speculative=result["speculative"],
        k_range=[result["k_min"], result["k_max"]],
        busy_fraction=round(result["busy_s"] / (workers * row["seconds"]), 3),
        replay_cpu_s=result["cpu_s"],
        cpu_ms_per_replay=round(1e3 * result["cpu_s"] / max(1, len(result["trials"])), 1),
    )  # fmt: skip
    return row


def _evaluate(data: Path, n: int, workers: int, backend: str) -> dict:
    run_dir = data / "policies" / "bench"
    result, row = _timed(
        lambda: evaluate(
            run_dir,
            data / f"eval-{backend}{workers}",
            n=n,
            workers=workers,
            backend=backend,
            device="cpu",
        )  # fmt: skip
    )
    row["outcomes"] = [result[k] for k in ("success", "partial", "failure")]
    return row


def _speedup(rows: dict) -> dict:
    out = {}
    for backend in ("local", "ray"):
        one, two = rows[f"{backend} x1"]["seconds"], rows[f"{backend} x2"]["seconds"]
        out[backend] = {"speedup": round(one / two, 2), "of_ideal": round(one / (2 * two), 2)}
        two_row, one_row = rows[f"{backend} x2"], rows[f"{backend} x1"]
        if "replay_cpu_s" in two_row:
            cpu_ratio = one_row["replay_cpu_s"] / two_row["replay_cpu_s"]
            out[backend]["of_ideal_cpu_est"] = round(two_row["busy_fraction"] * cpu_ratio, 3)
    return out


# -- the sweep's suspects -----------------------------------------------------------------


def _suspects(demo: Demo, step: float) -> dict:
    args = (TASK, demo.variant, demo.init, demo.x_o, demo.f, demo.arrays["t"])
    out: dict[str, Any] = {}
    ctx = mp.get_context("spawn")
    t = time.perf_counter()
    with cf.ProcessPoolExecutor(2, mp_context=ctx, initializer=_spawn_init, initargs=args) as ex:
        compile_s = list(ex.map(_spawned_compile_s, range(2)))
        out["spawn_start_s"] = round(time.perf_counter() - t - PING_S, 2)
    out["scene_compile_s_spawned"] = [round(c, 3) for c in compile_s]
    t = time.perf_counter()
    with open_pool(_timed_init, args, workers=2, backend="local") as pool:
        compile_s = pool.map(_compile_s, range(2))
        out["fork_start_s"] = round(time.perf_counter() - t - PING_S, 2)
    out["scene_compile_s_forked"] = [round(c, 3) for c in compile_s]
    with open_pool(_init, args, workers=2, backend="local") as pool:
        _, row = _timed(lambda: _batch_walk(pool, step))
        row["busy_fraction"] = round(pool.busy_s / (2 * row["seconds"]), 3)
    out["batch_walk_x2"] = row
    out["load_avg"] = _load()
    return out


def _spawn_init(*args: Any) -> None:
    t = time.perf_counter()
    _spawned["state"] = _init(*args)
    _spawned["compile_s"] = time.perf_counter() - t


def _spawned_compile_s(_: int) -> float:
    time.sleep(PING_S)  # keep this worker busy so the other one answers the other item
    return _spawned["compile_s"]


def _timed_init(*args: Any) -> float:
    t = time.perf_counter()
    _init(*args)
    return time.perf_counter() - t


def _compile_s(state: float, _: int) -> float:
    time.sleep(PING_S)
    return state


def _batch_walk(pool: EpisodePool, step: float) -> int:
    """The sweep before the fix: the default alone, then each side in batches of
    `workers` replays, each batch waiting for its slowest. Returns the replays run."""
    n = len(pool.map(_trial, [K_F_DEFAULT]))
    for side in (-1, 1):
        values = grid(side, step)
        for start in range(0, len(values), pool.workers):
            batch = pool.map(_trial, values[start : start + pool.workers])
            n += len(batch)
            if any(label != "success" for _, label, *_ in batch):
                break
    return n


# -- Ray and training -----------------------------------------------------------------------


def _noop_item(state: Any, item: int) -> int:
    return item


def _warm_ray() -> None:
    """Start Ray's workers and their imports once, as a running server would have."""
    with open_pool(TaskEnv, (TASK,), workers=2, backend="ray") as pool:
        pool.map(_noop_item, range(4))


def _ray_overhead() -> dict:
    import ray

    task = ray.remote(num_cpus=1, max_retries=0)(_noop_task)
    ray.get(task.remote())
    t = time.perf_counter()
    for _ in range(50):
        ray.get(task.remote())
    one_by_one = (time.perf_counter() - t) / 50
    t = time.perf_counter()
    ray.get([task.remote() for _ in range(500)])
    stream = (time.perf_counter() - t) / 500
    with open_pool(TaskEnv, (TASK,), workers=2, backend="ray") as pool:
        pool.map(_noop_item, range(4))
        t = time.perf_counter()
        pool.map(_noop_item, range(200))
        per_item = (time.perf_counter() - t) / 200
    return {
        "round_trip": round(1e3 * one_by_one, 2),
        "in_a_stream": round(1e3 * stream, 2),
        "pool_item_2_workers": round(1e3 * per_item, 2),
        "load_avg": _load(),
    }


def _noop_task() -> None:
    return None


def _train_rates(replays: list[str], data: Path, size: ModelSize, epochs: int) -> dict:
    out: dict[str, Any] = {}
    for nproc, threads in ((1, 1), (1, local_cpus()), (2, 1)):
        run_dir = data / "policies" / f"train-{nproc}-{threads}"
        load = _load()
        summary = train_policy(
            replays, run_dir, epochs=epochs, size=size, nproc=nproc, threads=threads
        )
        history = json.loads((run_dir / "metrics.json").read_text())["epochs"]
        seconds = [r["seconds"] for r in history]
        steady = sorted(seconds[1:] or seconds)[len(seconds[1:] or seconds) // 2]
        out[f"nproc {nproc} x{threads} threads"] = {
            "samples_per_s": round(summary["windows"] / steady, 1),
            "epoch_s": [round(s, 2) for s in seconds],
            "load_avg": [load, _load()],
        }
    out["windows"] = summary["windows"]
    one = max(v["samples_per_s"] for k, v in out.items() if k.startswith("nproc 1"))
    out["two_ranks_vs_best_one"] = round(out["nproc 2 x1 threads"]["samples_per_s"] / one, 2)
    return out
