"""The k_f sensitivity sweep (paper, Question 3).

From k_f = 0.0045, step 0.0001 down and up until a replay fails (upper cap 0.025);
the permissible range is the contiguous run of successful replays around 0.0045.
Every trial also measures the replay's force fidelity against the demo
(`dexforce_core.fidelity`).

Replays run on an episode pool (`dexforce_core.pool`), each worker compiling the scene
once. The walk keeps every worker busy: the default and both directions are replayed
at once, nearest to the default first, so a worker never waits for a batch to end.
Values past a direction's first failure may be replayed speculatively while that
failure is still running; their trials are dropped, so the result (range and trials)
is exactly the serial walk's whatever the number of workers or the backend.

Progress is the share of the serial walk's replays done out of those that may still
run: the whole grid both ways at first, less what a walk leaves out once it stops at a
failure. So it only grows, reaches 1 at the end, and an ETA extrapolated from it is an
upper bound that shortens when a walk stops early.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dexforce_core.constants import FRAME_HZ
from dexforce_core.control import K_F_DEFAULT, force_informed_targets
from dexforce_core.fidelity import Forces, fidelity_report
from dexforce_core.pipeline.episodes import replay_targets
from dexforce_core.pool import open_pool
from dexforce_core.tasks import TaskEnv
from dexforce_core.validate import finite_float

K_F_STEP = 0.0001
K_F_CAP = 0.025
SIDES = (-1, 1)


def _init(
    task: str, variant: str, init: dict, x_o: np.ndarray, f: np.ndarray, t: np.ndarray
) -> dict:
    """A worker's state: the compiled scene, the demo to replay and its forces."""
    env = TaskEnv(task, variant)
    return {"env": env, "init": init, "x_o": x_o, "f": f, "demo": Forces(t, f, env.info.fingers)}


def _trial(w: dict, k_f: float) -> tuple[float, str, str, dict]:
    """One replay at `k_f` -> (k_f, outcome label, reason, fidelity report)."""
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
    backend: str | None = None,
    step: float = K_F_STEP,
    progress: Callable[[float, str], None] | None = None,
    t: np.ndarray | None = None,
) -> dict:
    """Sweep k_f for one kinesthetic demo given as arrays x_o, f (T, n, 3) at times t (T,) s
    (None: frames at 30 Hz from 0).

    `step` is the paper's 0.0001 m/N by default (coarser steps make quick checks);
    `workers`/`backend` choose the pool (default: the backend's CPUs). Returns {"k_min",
    "k_max" (None if 0.0045 itself fails), "default_ok", "trials": [[k_f, label, reason,
    fidelity], ...] sorted by k_f, "workers", "backend", "step", "speculative" (replays
    run past a failure and dropped), "busy_s" / "cpu_s" (worker wall / CPU seconds spent
    replaying)}; `fidelity` is the replay's `fidelity_report` against the demo.
    """
    step = finite_float("sweep step (m/N)", step, lo=1e-5, hi=0.01)
    t = np.arange(len(f)) / FRAME_HZ if t is None else t
    walk = Walk(step)
    initargs = (task, variant, init, x_o, f, t)
    with open_pool(_init, initargs, workers=workers, backend=backend) as pool:
        while not walk.finished():
            while pool.outstanding < pool.workers and (k := walk.next_value()) is not None:
                pool.submit(_trial, k)
            record = pool.next_done().result()
            walk.record(record)
            if progress and not walk.finished():
                progress(walk.fraction(), f"k_f={record[0]:.4f}: {record[1]}")
        n_workers, kind, busy_s, cpu_s = pool.workers, pool.backend, pool.busy_s, pool.cpu_s
    ok = walk.default_ok
    if progress:
        span = f"permissible k_f [{walk.end(-1):.4f}, {walk.end(1):.4f}]"
        progress(1.0, span if ok else f"k_f={K_F_DEFAULT:.4f} fails")
    return {
        "k_min": walk.end(-1) if ok else None,
        "k_max": walk.end(1) if ok else None,
        "default_ok": ok,
        "trials": [list(r) for r in walk.kept()],
        "workers": n_workers,
        "backend": kind,
        "step": step,
        "speculative": walk.speculative(),
        "busy_s": round(busy_s, 3),
        "cpu_s": round(cpu_s, 3),
    }


class Walk:
    """Which k_f to replay next and when the range is known; records are (k_f, label, ...).

    Each direction is replayed in order from the default outwards; `fail_at[d]` is the
    nearest index known to fail, past which nothing is sent any more.
    """

    def __init__(self, step: float) -> None:
        self.values = {d: grid(d, step) for d in SIDES}
        self.records: dict[float, tuple] = {}
        self.sent_default = False
        self.next_index = dict.fromkeys(SIDES, 0)
        self.fail_at: dict[int, int | None] = dict.fromkeys(SIDES, None)
        self._fraction = 0.0

    @property
    def default_ok(self) -> bool:
        rec = self.records.get(K_F_DEFAULT)
        return rec is not None and rec[1] == "success"

    def _limit(self, d: int) -> int:
        """Indices below this one may still matter on side `d` (the failure included)."""
        at = self.fail_at[d]
        return len(self.values[d]) if at is None else at + 1

    def next_value(self) -> float | None:
        """The next k_f to replay, or None while nothing more is worth sending."""
        if not self.sent_default:
            self.sent_default = True
            return K_F_DEFAULT
        if K_F_DEFAULT in self.records and not self.default_ok:
            return None
        open_sides = [(self.next_index[d], d) for d in SIDES if self.next_index[d] < self._limit(d)]
        if not open_sides:
            return None
        i, d = min(open_sides)
        self.next_index[d] += 1
        return self.values[d][i]

    def record(self, rec: tuple) -> None:
        k_f = rec[0]
        self.records[k_f] = rec
        if k_f == K_F_DEFAULT or rec[1] == "success":
            return
        d = -1 if k_f < K_F_DEFAULT else 1
        i = self.values[d].index(k_f)
        if self.fail_at[d] is None or i < self.fail_at[d]:  # type: ignore[operator]
            self.fail_at[d] = i

    def _missing(self) -> int:
        """Replays the serial walk still needs."""
        if K_F_DEFAULT not in self.records:
            return 1 + sum(len(v) for v in self.values.values())
        if not self.default_ok:
            return 0
        return sum(
            1 for d in SIDES for k in self.values[d][: self._limit(d)] if k not in self.records
        )

    def finished(self) -> bool:
        return K_F_DEFAULT in self.records and self._missing() == 0

    def kept(self) -> list[tuple]:
        """The records the serial walk would have made, sorted by k_f."""
        keep = [K_F_DEFAULT]
        if self.default_ok:
            keep += [k for d in SIDES for k in self.values[d][: self._limit(d)]]
        return sorted((self.records[k] for k in keep if k in self.records), key=lambda r: r[0])

    def speculative(self) -> int:
        return len(self.records) - len(self.kept())

    def end(self, d: int) -> float:
        """The last successful k_f on side `d` (the default when its neighbour fails)."""
        at = self.fail_at[d]
        if at is None:
            return self.values[d][-1]
        return self.values[d][at - 1] if at > 0 else K_F_DEFAULT

    def fraction(self) -> float:
        """Share of the serial walk's replays done, as far as it is known (monotone)."""
        done = len(self.kept())
        self._fraction = max(self._fraction, done / max(1, done + self._missing()))
        return self._fraction
