"""The k_f sensitivity sweep (paper, Question 3).

From k_f = 0.0045, step 0.0001 down and up until a replay fails (upper cap 0.025);
the permissible range is the contiguous run of successful replays around 0.0045.
Every trial also measures the replay's force fidelity against the demo
(`dexforce_core.fidelity`).
Replays run in worker processes in batches; a batch may replay values past the first
failure, but the range is read in order, so it never depends on the number of workers.

Progress is the share of replays done out of those that may still run: the whole grid
both ways at first, less what a walk leaves out when it stops at a failure. So it only
grows (down then up is one bar), reaches 1 at the end, and an ETA extrapolated from it
is an upper bound that shortens when a walk stops early.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
from collections.abc import Callable

import numpy as np

from dexforce_core.constants import FRAME_HZ
from dexforce_core.control import K_F_DEFAULT, force_informed_targets
from dexforce_core.fidelity import Forces, fidelity_report
from dexforce_core.pipeline.episodes import replay_targets
from dexforce_core.tasks import TaskEnv
from dexforce_core.validate import finite_float

K_F_STEP = 0.0001
K_F_CAP = 0.025

_worker: dict = {}


def _init(
    task: str, variant: str, init: dict, x_o: np.ndarray, f: np.ndarray, t: np.ndarray
) -> None:
    env = TaskEnv(task, variant)
    demo = Forces(t, f, env.info.fingers)
    _worker.update(env=env, init=init, x_o=x_o, f=f, demo=demo)


def _trial(k_f: float) -> tuple[float, str, str, dict]:
    """(k_f, outcome label, reason, fidelity report) of one replay."""
    w = _worker
    ep = replay_targets(w["env"], w["init"], force_informed_targets(w["x_o"], w["f"], k_f))
    fidelity = fidelity_report(w["demo"], Forces.of(ep.arrays, ep.fingers))
    return k_f, ep.outcome.label, ep.outcome.reason, fidelity


def grid(direction: int, step: float = K_F_STEP) -> list[float]:
    """k_f values from the default outwards: down to 0 (inclusive) or up to the cap, never
    past either (a step that does not divide the span stops short of it)."""
    span = K_F_DEFAULT if direction < 0 else K_F_CAP - K_F_DEFAULT
    n = int(np.floor(span / step + 1e-9))
    return [round(K_F_DEFAULT + direction * step * i, 6) for i in range(1, n + 1)]


def sweep_arrays(
    task: str,
    init: dict,
    x_o: np.ndarray,
    f: np.ndarray,
    *,
    variant: str = "default",
    workers: int | None = None,
    step: float = K_F_STEP,
    progress: Callable[[float, str], None] | None = None,
    t: np.ndarray | None = None,
) -> dict:
    """Sweep k_f for one kinesthetic demo given as arrays x_o, f (T, n, 3) at times t (T,) s
    (None: frames at 30 Hz from 0).

    `step` is the paper's 0.0001 m/N by default (coarser steps make quick checks).
    Returns {"k_min", "k_max" (None if 0.0045 itself fails), "default_ok", "trials":
    [[k_f, label, reason, fidelity], ...] sorted by k_f, "workers"}; `fidelity` is the
    replay's `fidelity_report` against the demo.
    """
    workers = max(1, workers or os.cpu_count() or 1)
    step = finite_float("sweep step (m/N)", step, lo=1e-5, hi=0.01)
    t = np.arange(len(f)) / FRAME_HZ if t is None else t
    ctx = mp.get_context("spawn")
    trials: dict[float, tuple] = {}
    grids = {direction: grid(direction, step) for direction in (-1, 1)}
    bar = _Bar(progress, 1 + sum(len(g) for g in grids.values()))
    with cf.ProcessPoolExecutor(
        workers, mp_context=ctx, initializer=_init, initargs=(task, variant, init, x_o, f, t)
    ) as pool:
        trials.update({k: tuple(rest) for k, *rest in pool.map(_trial, [K_F_DEFAULT])})
        ends = {}
        ok = trials[K_F_DEFAULT][0] == "success"
        bar.ran(1, f"k_f={K_F_DEFAULT:.4f} {trials[K_F_DEFAULT][0]}")
        if ok:
            for direction in (-1, 1):
                ends[direction] = _walk(pool, grids[direction], workers, trials, bar, direction)
    bar.finish(f"permissible k_f [{ends[-1]:.4f}, {ends[1]:.4f}]" if ok else "k_f=0.0045 fails")
    return {
        "k_min": ends[-1] if ok else None,
        "k_max": ends[1] if ok else None,
        "default_ok": ok,
        "trials": [[k, *trials[k]] for k in sorted(trials)],
        "workers": workers,
        "step": step,
    }


class _Bar:
    """Replays done out of those that may still run (see the module docstring)."""

    def __init__(self, progress: Callable[[float, str], None] | None, planned: int) -> None:
        self._progress, self.planned, self.done = progress, planned, 0

    def ran(self, n: int, message: str, skipped: int = 0) -> None:
        """`n` more replays ran; `skipped` planned ones will not (a walk stopped)."""
        self.done += n
        self.planned -= skipped
        if self._progress is not None and self.done < self.planned:
            self._progress(self.done / self.planned, message)

    def finish(self, message: str) -> None:
        if self._progress is not None:
            self._progress(1.0, message)


def _walk(
    pool: cf.Executor, values: list[float], batch: int, trials: dict, bar: _Bar, direction: int
) -> float:
    """Replay `values` in order (batches of `batch`) until one fails; return the last
    successful value (the default when the first neighbour fails)."""
    last_ok = K_F_DEFAULT
    side = "down" if direction < 0 else "up"
    for start in range(0, len(values), batch):
        chunk = values[start : start + batch]
        for k, *outcome in pool.map(_trial, chunk):
            trials[k] = tuple(outcome)
        for k in chunk:
            if trials[k][0] != "success":
                left = len(values) - start - len(chunk)
                bar.ran(len(chunk), f"sweeping {side}: k_f={k:.4f} fails", skipped=left)
                return last_ok
            last_ok = k
        bar.ran(len(chunk), f"sweeping {side}: k_f={last_ok:.4f} ok")
    return last_ok
